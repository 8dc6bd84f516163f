#pragma once
// The recorded exchanges of tests/replay/ (its README has the format): a provenance header, settings, and a
// body of entries, each one line "<mark> <text>". The text escapes the bytes that a line cannot hold; a
// test replays the body and writes what it saw in the same form, so that a recording and a replay diff
// line by line, and a regenerated file differs from the old one only where the replay did.

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace handeye::testing {

struct ReplayEntry {
  char mark;         // '>' sent by the client, '<' by the server, '~' a connection event, ...
  std::string text;  // after the mark and one space, escapes as written
};

struct ReplayFile {
  std::vector<std::string> header;              // the '#' lines, as written
  std::map<std::string, std::string> settings;  // "@ key = value"
  std::vector<ReplayEntry> body;
};

// Reads a replay file; a line that is neither header, setting, entry nor blank is an entry with mark '?',
// so that the replay's transcript shows it and the test fails.
inline ReplayFile read_replay(const std::filesystem::path& file) {
  ReplayFile r;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    if (line[0] == '#') {
      r.header.push_back(line);
    } else if (line.starts_with("@ ") && line.find(" = ") != std::string::npos) {
      const size_t eq = line.find(" = ");
      r.settings[line.substr(2, eq - 2)] = line.substr(eq + 3);
    } else if (line.size() >= 2 && line[1] == ' ') {
      r.body.push_back({line[0], line.substr(2)});
    } else {
      r.body.push_back({'?', line});
    }
  }
  return r;
}

// The file's text from its parts: what a replay writes back.
inline std::string replay_text(const ReplayFile& r) {
  std::string out;
  for (const auto& h : r.header) out += h + "\n";
  out += "\n";
  for (const auto& [key, value] : r.settings) out += "@ " + key + " = " + value + "\n";
  if (!r.settings.empty()) out += "\n";
  for (const auto& e : r.body) out += std::string(1, e.mark) + " " + e.text + "\n";
  return out;
}

// The bytes of an entry's text: \0 \r \n \t \\ \| \xNN. With `segments`, an unescaped | cuts the bytes
// into TCP segments (sent with a pause between); without, | is a byte like any other.
inline std::vector<std::string> unescape_segments(std::string_view text, bool segments) {
  std::vector<std::string> out(1);
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (segments && c == '|') {
      out.emplace_back();
    } else if (c != '\\' || i + 1 == text.size()) {
      out.back() += c;
    } else if (const char e = text[++i];
               e == 'x' && i + 2 < text.size() && std::isxdigit(text[i + 1]) && std::isxdigit(text[i + 2])) {
      out.back() += static_cast<char>(std::stoi(std::string(text.substr(i + 1, 2)), nullptr, 16));
      i += 2;
    } else {
      out.back() += e == '0' ? '\0' : e == 'r' ? '\r' : e == 'n' ? '\n' : e == 't' ? '\t' : e;
    }
  }
  return out;
}

inline std::string unescape(std::string_view text) {
  return unescape_segments(text, false).front();
}

// The escaped form of bytes (what unescape reads back): printable ASCII as it is, the rest escaped.
inline std::string escape(std::string_view bytes) {
  std::string out;
  for (const char c : bytes) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '\\')
      out += "\\\\";
    else if (c == '\0')
      out += "\\0";
    else if (c == '\r')
      out += "\\r";
    else if (c == '\n')
      out += "\\n";
    else if (c == '\t')
      out += "\\t";
    else if (u >= 0x20 && u < 0x7f)
      out += c;
    else {
      char hex[5];
      std::snprintf(hex, sizeof hex, "\\x%02X", u);
      out += hex;
    }
  }
  return out;
}

// Whether `bytes` matches the escaped `pattern`, in which {*} stands for any bytes (none or more): the
// fields a replay cannot fix in advance, such as the daemon's version or a port number.
inline bool matches(std::string_view pattern, std::string_view bytes) {
  constexpr std::string_view kAny = "{*}";
  std::vector<std::string> pieces;
  for (size_t start = 0;;) {
    const size_t at = pattern.find(kAny, start);
    pieces.push_back(unescape(pattern.substr(start, at - start)));
    if (at == std::string_view::npos) break;
    start = at + kAny.size();
  }
  if (pieces.size() == 1) return pieces[0] == bytes;
  if (!bytes.starts_with(pieces.front()) || !bytes.substr(pieces.front().size()).ends_with(pieces.back()))
    return false;
  size_t at = pieces.front().size();
  const size_t end = bytes.size() - pieces.back().size();
  for (size_t i = 1; i + 1 < pieces.size(); ++i) {
    at = bytes.find(pieces[i], at);
    if (at == std::string_view::npos || at + pieces[i].size() > end) return false;
    at += pieces[i].size();
  }
  return true;
}

// The entry a replay writes for what it saw: the recorded one when it matches (its wildcards kept), else
// the bytes seen.
inline ReplayEntry seen(const ReplayEntry& recorded, std::string_view bytes) {
  return matches(recorded.text, bytes) ? recorded : ReplayEntry{recorded.mark, escape(bytes)};
}

// The replay files of tests/replay/<kind>, by name.
inline std::vector<std::filesystem::path> replay_files(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> out;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".txt") out.push_back(e.path());
  std::ranges::sort(out);
  return out;
}

}  // namespace handeye::testing
