# The bag readers (ROS 2 and ROS 1) are ROS-free and part of the core library: tested with or
# without ROS. The test also uses the private storage layer (src/io_ros2/storage.h) to check raw
# messages.
vinsm_add_test(test_io_ros2 SOURCES test_cdr.cpp test_ros2_bag.cpp test_ros2_writer.cpp
               test_bag_round_trip.cpp test_ros1_bag.cpp)
target_include_directories(test_io_ros2 PRIVATE ${PROJECT_SOURCE_DIR}/src/io_ros2)
