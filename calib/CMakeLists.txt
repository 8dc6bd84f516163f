# calib: the math and the vision. Pure: no sockets, no threads, no devices, no files.
add_library(handeye_calib
  capture.cpp
  chessboard.cpp
  conic.cpp
  dataset.cpp
  laser_profile.cpp
  kinematic_error.cpp
  linear_solve.cpp
  ml_refine.cpp
  points_csv.cpp
  pose_plan.cpp
  report_text.cpp
  result_format.cpp
  robot_calib.cpp
  robot_model.cpp
  run_policy.cpp
  run_state.cpp
  run_target.cpp
  sawtooth.cpp
  sensor_calib.cpp
  sensor_model.cpp
  solve.cpp
  sphere.cpp
  stripe.cpp
  verify.cpp
)
target_include_directories(handeye_calib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(handeye_calib
  PUBLIC handeye_core Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json ${OpenCV_LIBS}
  PRIVATE Ceres::ceres handeye_warnings)
# The stripe pass streams every pixel of every frame; let the compiler vectorise it fully.
set_source_files_properties(stripe.cpp PROPERTIES COMPILE_OPTIONS "-O3")
