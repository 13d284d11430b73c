cmake_minimum_required(VERSION 3.18)
project(tagan_examples C)

set(TAGAN_LIB_DIR "" CACHE PATH "Folder with libtagan_capi.so (cargo's target/release)")
set(TAGAN_INCLUDE_DIR "" CACHE PATH "Folder with tagan.h (runtime/capi/include)")
find_library(TAGAN_CAPI NAMES tagan_capi PATHS ${TAGAN_LIB_DIR} NO_DEFAULT_PATH REQUIRED)

add_executable(replay replay.c)
set_target_properties(replay PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_include_directories(replay PRIVATE ${TAGAN_INCLUDE_DIR})
target_link_libraries(replay PRIVATE ${TAGAN_CAPI} pthread dl m)
