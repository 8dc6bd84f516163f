# proto: the PLC line protocol (PROTOCOL.md). Pure: no sockets, no threads, no I/O.
add_library(handeye_proto line_splitter.cpp modbus_map.cpp reply.cpp request.cpp tokens.cpp)
target_include_directories(handeye_proto PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(handeye_proto PUBLIC handeye_core fmt::fmt PRIVATE handeye_warnings)
