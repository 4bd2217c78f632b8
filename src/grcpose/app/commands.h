#pragma once

#include <CLI/CLI.hpp>

namespace grcpose::app {

// Each subcommand registers its flags on `app` and sets a callback that runs it. Callbacks throw
// InputError / OptionsError for bad input (main prints them and exits 2).
void AddSynthCommand(CLI::App& app);
void AddEvalCommand(CLI::App& app);
void AddTrackCommand(CLI::App& app);
void AddDemoCommand(CLI::App& app);
void AddAdaptCommand(CLI::App& app);
// One line for --version: the libtorch module the posterior adapter loads, or why there is none.
std::string AdapterModuleLine();

}  // namespace grcpose::app
