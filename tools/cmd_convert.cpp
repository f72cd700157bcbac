// trail_odom convert RECORDING --config FILE --out DIR: a ROS bag -> dataset directory
// (DESIGN.md section 7), with the topics, layouts and calibration of the config's `bag:`
// section (sensors/bag/bag_config.hpp).
#include <CLI/CLI.hpp>
#include <cstdlib>
#include <iostream>
#include <memory>

#include "estimator/pipeline.hpp"
#include "tools/commands.hpp"
#include "tools/run_support.hpp"

#if TRAIL_HAVE_BAG
#include "sensors/bag/bag_reader.hpp"
#include "sensors/bag/convert.hpp"
#endif

namespace trail::tools {

namespace {
struct ConvertArgs {
  std::string input, config, out;
  bool quiet = false;
};

int convert_command(const ConvertArgs& a) {
#if TRAIL_HAVE_BAG
  namespace bag = sensors::bag;
  std::string err;
  bag::BagConfig config;
  if (!bag::load_bag_config_yaml(a.config, &config, &err)) {
    std::cerr << "trail_odom convert: " << err << "\n";
    return 1;
  }
  bag::BagReader reader;
  if (!reader.open(a.input, config, &err)) {
    std::cerr << "trail_odom convert: " << err << "\n";
    return 1;
  }
  std::cerr << "convert: " << a.input << ": " << reader.message_count()
            << " messages on the configured topics\n";
  estimator::Progress bar("convert (messages)", long(reader.message_count()), !a.quiet);
  const bool ok = bag::convert_to_dataset(reader, a.out, &err,
                                          [&](std::int64_t n) { bar.update(long(n)); });
  bar.finish();
  if (!ok) {
    std::cerr << "trail_odom convert: " << err << "\n";
    return 1;
  }
  for (const auto& line : reader.stats().summary()) std::cout << line << "\n";
  std::cout << "wrote " << a.out << " (sequence " << reader.sequence() << ")\n";
  return 0;
#else
  std::cerr << "trail_odom convert: " << a.input
            << ": this build reads no ROS bags (trail_sensors_bag was not built: install "
               "librosbag-storage-dev libfastcdr-dev libsqlite3-dev libzstd-dev liblz4-dev, scripts/install-deps.sh, "
               "and re-run cmake)\n";
  return 1;
#endif
}
}  // namespace

void add_convert_command(CLI::App& app) {
  auto a = std::make_shared<ConvertArgs>();
  auto* cmd = app.add_subcommand("convert", "Convert a ROS bag into a dataset directory");
  cmd->add_option("recording", a->input,
                  "ROS 1 .bag, ROS 2 .db3 or .mcap file, or ROS 2 bag directory")
      ->required();
  cmd->add_option("--config", a->config,
                  "YAML preset with a bag: section (e.g. config/ti_mmwave_demo.yaml)")
      ->required();
  cmd->add_option("--out", a->out, "dataset directory to write")->required();
  cmd->add_flag("--quiet", a->quiet, "no progress bar");
  cmd->callback([a] {
    const int rc = convert_command(*a);
    if (rc != 0) std::exit(rc);
  });
}

}  // namespace trail::tools
