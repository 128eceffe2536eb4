# sources of the camera module
