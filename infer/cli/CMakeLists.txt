# sed_cli: the command-line conventions of every binary's main(). Not in sed_base, which is
# installed with the client: a robot project need not have CLI11.
sed_library(sed_cli cli_main.cc)
target_link_libraries(sed_cli PUBLIC sed_base CLI11::CLI11 nlohmann_json::nlohmann_json)
