# io: files on disk. Crash-safe writing, dataset directories (DESIGN.md section 5) with the image pipeline
# over their captures, TOML configuration read key by key with located errors, directories as tar archives.
find_package(tomlplusplus REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBARCHIVE REQUIRED IMPORTED_TARGET libarchive)  # a run directory as a tar download

add_library(handeye_io files.cpp dataset_io.cpp robot_views.cpp config_file.cpp tar_archive.cpp)
target_include_directories(handeye_io PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(handeye_io PUBLIC handeye_calib fmt::fmt ${OpenCV_LIBS} PRIVATE tomlplusplus::tomlplusplus PkgConfig::LIBARCHIVE handeye_warnings)
