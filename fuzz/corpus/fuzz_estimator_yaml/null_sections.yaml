frontend:
coordinator: ~
backend: {}
