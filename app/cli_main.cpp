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

  registerSynthCommands(app, globals);
  registerMosaicCommand(app, globals);
  registerBenchCommand(app, globals);
  registerBenchSuite(app, globals);  // after bench: adds `bench all` to it
  registerAerialCommands(app, globals);
  registerLatticeCommands(app, globals);
  registerCleanCommand(app, globals);
  registerSemanticsCommands(app, globals);
  registerModelCommands(app, globals);
  registerBenchModelCommand(app, globals);  // after registerBenchCommand: adds `bench model`
  registerSceneSemanticsCommands(app, globals);
  registerFacadeCommand(app, globals);
  registerSemanticsEval(app, globals);  // after registerLatticeCommands: adds to `eval`
  registerAerialEval(app, globals);
  registerSequenceEval(app, globals);   // eval sequence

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
