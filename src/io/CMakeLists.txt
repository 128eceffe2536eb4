# sources of the io module
