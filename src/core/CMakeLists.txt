target_sources(vinsm PRIVATE diagnostics.cpp geometry.cpp)
