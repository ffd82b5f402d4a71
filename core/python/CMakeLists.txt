# The nanobind extension vtvl._core: thin bindings over the core library.
file(GLOB VTVL_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
nanobind_add_module(_core NB_STATIC ${VTVL_PY_SOURCES})
target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../src)
target_link_libraries(_core PRIVATE vtvl vtvl_sil_plant)
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/module.cpp PROPERTIES
  COMPILE_DEFINITIONS "VTVL_VERSION=\"${PROJECT_VERSION}\";VTVL_GIT_COMMIT=\"${VTVL_GIT_COMMIT}\"")
install(TARGETS _core LIBRARY DESTINATION vtvl)

# Type stubs of the extension (nanobind's stubgen imports the built module), installed beside it;
# vtvl/py.typed marks the package as typed.
nanobind_add_stub(_core_stub MODULE _core OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/_core.pyi
  PYTHON_PATH $<TARGET_FILE_DIR:_core> DEPENDS _core)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/_core.pyi DESTINATION vtvl)
