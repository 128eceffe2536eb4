# sources of the config module
