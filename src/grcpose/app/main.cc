// grcpose command line: the only place that parses configuration.

#include <fmt/core.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <new>
#include <string>

#include "grcpose/app/commands.h"
#include "grcpose/core/allocator.h"
#include "grcpose/core/error.h"

int main(int argc, char** argv) {
  grcpose::KeepFreedMemoryInProcess();  // faster frames on VMs; see core/allocator.h
  CLI::App app{"grcpose: prior-free 6D object pose tracking (GRC-Pose)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", [] {
    std::string text = "grcpose " GRCPOSE_VERSION;
#ifdef GRCPOSE_HAVE_CMD_ADAPT
    text += "\n" + grcpose::app::AdapterModuleLine();
#endif
    return text;
  });
#ifdef GRCPOSE_HAVE_CMD_DEMO
  grcpose::app::AddDemoCommand(app);
#endif
#ifdef GRCPOSE_HAVE_CMD_SYNTH
  grcpose::app::AddSynthCommand(app);
#endif
#ifdef GRCPOSE_HAVE_CMD_TRACK
  grcpose::app::AddTrackCommand(app);
#endif
#ifdef GRCPOSE_HAVE_CMD_EVAL
  grcpose::app::AddEvalCommand(app);
#endif
#ifdef GRCPOSE_HAVE_CMD_ADAPT
  grcpose::app::AddAdaptCommand(app);
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  } catch (const grcpose::InputError& e) {
    fmt::print(stderr, "grcpose: error: {}\n", e.what());
    return 2;
  } catch (const grcpose::OptionsError& e) {
    fmt::print(stderr, "grcpose: invalid options: {}\n", e.what());
    return 2;
  } catch (const std::bad_alloc& e) {
    // The readers turn oversized inputs into InputError; an allocation failure that still
    // escapes is most likely an input declaring more data than memory holds.
    fmt::print(stderr, "grcpose: error: out of memory ({}); an input may be damaged or too large\n",
               e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "grcpose: internal error: {}\n", e.what());
    return 1;
  }
  return 0;
}
