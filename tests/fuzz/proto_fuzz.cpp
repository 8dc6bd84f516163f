// The PLC line protocol as the daemon reads it from a client: the byte stream cut by LineSplitter (every
// line-end mode, the stream split across two reads), each line's tag, the request; and each line as a
// reply, as handeyectl reads the daemon's. A reply that parses formats back to itself.

#include "proto/protocol.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace {

using namespace handeye::proto;
using handeye::fuzz::check;

void request(std::string_view line) {
  check(line.size() <= kMaxLineBytes, "LineSplitter hands out at most kMaxLineBytes");
  const auto tagged = split_tag(line);
  if (!tagged) return;
  if (const auto r = parse_request(tagged->request)) {
    check(!name(*r).empty(), "every request has a name");
    (void)refused_while_busy(*r);
  }
}

void reply(std::string_view line) {
  const auto r = parse_reply(line);
  if (!r || !r->ok) return;
  const auto again = parse_reply(format_ok(r->fields));
  check(again && again->fields == r->fields, "format_ok(parse_reply(line)) parses to the same fields");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes = handeye::fuzz::text(data, size);
  const size_t cut = size == 0 ? 0 : data[0] % (size + 1);  // where the first read ends
  for (const LineEnd end : {LineEnd::lf, LineEnd::cr, LineEnd::any}) {
    LineSplitter splitter(end);
    for (const std::string_view part : {bytes.substr(0, cut), bytes.substr(cut)})
      for (const LineSplitter::Line& line : splitter.feed(part)) {
        if (!line) continue;
        request(*line);
        reply(*line);
      }
  }
  return 0;
}
