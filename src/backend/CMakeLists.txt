# Every .cpp of this module belongs to the vinsm library.
file(GLOB _module_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
target_sources(vinsm PRIVATE ${_module_sources})
