// facadelab-cli: batch front end. Every subcommand runs the same engine pipeline jobs as the
// editor. Exit 0 on success, 1 on bad input ("error: ..." on stderr), 2 on bad usage.
#include <iostream>

#include <opencv2/core/utility.hpp>

#include "app/cli/cli_common.h"
#include "facadelab_version.h"
#include "engine/core/error.h"

int main(int argc, char** argv) {
  using namespace fl::cli;
  cv::setNumThreads(cv::getNumberOfCPUs());
  CLI::App app{"facadelab-cli — clean facade texture maps from images (batch mode)",
               "facadelab-cli"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "facadelab-cli " FACADELAB_VERSION);
  Globals globals;
  app.add_flag("--json", globals.json, "Print a machine-readable JSON report on stdout");
  app.add_flag("-q,--quiet", globals.quiet, "No progress output");
  app.fallthrough();

  // Every command module, once; groups shared by several (bench, eval) are got-or-created by
  // whichever registers first (command_groups.h), so the order is only that of --help.
  using Register = void (*)(CLI::App&, const Globals&);
  static constexpr Register kModules[] = {
      registerSynthCommands,  registerMosaicCommand,      registerCleanCommand,
      registerAerialCommands, registerLatticeCommands,    registerSemanticsCommands,
      registerSceneSemanticsCommands,                     registerFacadeCommand,
      registerModelCommands,  registerBenchCommand,       registerBenchSuite,
      registerBenchModelCommand,                          registerSemanticsEval,
      registerAerialEval,     registerSequenceEval,
  };
  for (Register add : kModules) add(app, globals);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return kExitOk;
  } catch (const CLI::CallForAllHelp&) {
    std::cout << app.help("", CLI::AppFormatMode::All);
    return kExitOk;
  } catch (const CLI::CallForVersion& e) {
    // A CLI::Success whose message is the version string: printed, not swallowed with the rest.
    std::cout << e.what() << "\n";
    return kExitOk;
  } catch (const CLI::Success&) {
    return kExitOk;
  } catch (const CLI::ParseError& e) {
    // Subcommand help (CMD --help) is reported by CLI11 as CallForHelp from the subcommand.
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);
    std::cerr << "error: " << e.what() << "\n(run with --help for usage)\n";
    return kExitUsage;
  } catch (const fl::OptionError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitUsage;
  } catch (const fl::Cancelled&) {
    std::cerr << "cancelled: no output was written\n";
    return 130;
  } catch (const fl::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitBadInput;
  }
  return kExitOk;
}
