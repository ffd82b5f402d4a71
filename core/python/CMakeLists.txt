# The nanobind extension vtvl._core: thin bindings over the core library.
file(GLOB VTVL_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
nanobind_add_module(_core NB_STATIC ${VTVL_PY_SOURCES})
target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../src)
target_link_libraries(_core PRIVATE vtvl)
target_compile_definitions(_core PRIVATE VTVL_VERSION="${PROJECT_VERSION}" VTVL_GIT_COMMIT="${VTVL_GIT_COMMIT}")
install(TARGETS _core LIBRARY DESTINATION vtvl)
