# sources of the eval module
