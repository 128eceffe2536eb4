# sources of the sim module
