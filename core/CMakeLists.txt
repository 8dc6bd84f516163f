# core: what every room shares, and proto and drivers need without the math of calib: Error and Result
# (error.hpp), one reader of whole-text numbers (parse_number.hpp), the Epson pose convention
# (epson_pose), the joint angles (joints.hpp) and a controller's reading of its flange, pose and joints
# (flange_reading.hpp). Pure, like calib.
add_library(handeye_core epson_pose.cpp)
target_include_directories(handeye_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(handeye_core PUBLIC Eigen3::Eigen PRIVATE handeye_warnings)
