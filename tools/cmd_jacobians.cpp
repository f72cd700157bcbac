#include <CLI/CLI.hpp>
#include <cstdlib>
#include <iostream>

#include "tools/commands.hpp"

namespace trail::tools {
void add_jacobians_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("jacobians", "(not implemented yet)");
  cmd->callback([] {
    std::cerr << "trail_odom jacobians: not implemented yet\n";
    std::exit(2);
  });
}
}  // namespace trail::tools
