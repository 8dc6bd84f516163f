# report: the paper's Tables 3 and 4 beside ours, over one or more runs, as text and as one self-contained
# HTML page with inline SVG plots (handeye report; the operator's console will serve the same page).
add_library(handeye_report model.cpp tables.cpp html.cpp svg.cpp summary.cpp)
target_include_directories(handeye_report PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(handeye_report PUBLIC handeye_calib handeye_io PRIVATE handeye_warnings)
