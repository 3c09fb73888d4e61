# The `efflow` command: one binary, one file per subcommand in apps/commands/.
file(GLOB command_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/commands/*.cc)
add_executable(efflow main.cc command.cc ${command_sources})
target_link_libraries(efflow PRIVATE efflow::core CLI11::CLI11 nlohmann_json::nlohmann_json)
target_include_directories(efflow PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
install(TARGETS efflow RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
