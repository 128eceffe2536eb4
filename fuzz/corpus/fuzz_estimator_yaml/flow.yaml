backend: {window_size: 4, num_threads: 2}
sequential: false
