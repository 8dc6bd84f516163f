// dataset.json, the index of a dataset directory: what parses writes back (dataset_json) to a document
// that parses to the same dataset.

#include "calib/dataset.hpp"
#include "tests/fuzz/fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using handeye::fuzz::check;
  const auto ds = handeye::parse_dataset_json(handeye::fuzz::text(data, size), "dataset.json");
  if (!ds) return 0;
  const auto again = handeye::parse_dataset_json(handeye::dataset_json(*ds), "written");
  check(again.has_value(), "dataset_json() of a parsed dataset parses");
  check(again->captures.size() == ds->captures.size() && again->kind() == ds->kind() &&
            again->sensor == ds->sensor,
        "dataset_json() keeps the captures, the target kind and the sensor");
  for (size_t i = 0; i < ds->captures.size(); ++i)
    check(again->captures[i].joints == ds->captures[i].joints, "dataset_json() keeps every capture's joints");
  return 0;
}
