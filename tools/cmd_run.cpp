#include <CLI/CLI.hpp>
#include <cstdlib>
#include <iostream>

#include "tools/commands.hpp"

namespace trail::tools {
void add_run_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("run", "(not implemented yet)");
  cmd->callback([] {
    std::cerr << "trail_odom run: not implemented yet\n";
    std::exit(2);
  });
}
}  // namespace trail::tools
