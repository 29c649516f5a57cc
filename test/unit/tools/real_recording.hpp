#pragma once
// The real Qualisys recording shared on this machine, and an independent count of its
// raw text (no hand_ik code), for tests that check readers and importers against it.
#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace hand_ik::test {

inline constexpr const char* kRealRecordingMissing =
    "the real recording is not on this machine: set HAND_IK_REAL_RECORDING to "
    "qualisys_right_hand_glove.tsv";

/// $HAND_IK_REAL_RECORDING if set, else ../shared/data/qualisys_right_hand_glove.tsv beside
/// the repository (the tests run in its root), else /work/shared/data/...; "" if absent.
inline std::string realRecordingPath() {
  const char* env = std::getenv("HAND_IK_REAL_RECORDING");
  if (env != nullptr) return std::ifstream(env).good() ? std::string(env) : std::string();
  for (const char* path : {"../shared/data/qualisys_right_hand_glove.tsv",
                           "/work/shared/data/qualisys_right_hand_glove.tsv"})
    if (std::ifstream(path).good()) return path;
  return std::string();
}

struct RawTsvCounts {
  std::vector<std::string> labels;    // from the MARKER_NAMES line
  std::size_t rows{0};                // lines that start with a digit
  std::vector<std::size_t> occluded;  // per label: rows with an empty or "nan" coordinate
};

/// Counts from the raw text, assuming the `Frame Time x y z ...` column layout.
inline RawTsvCounts countRawTsv(const std::string& path) {
  RawTsvCounts c;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::vector<std::string> f;
    std::stringstream s(line);
    std::string field;
    while (std::getline(s, field, '\t')) f.push_back(field);
    if (line.size() > 0 && line.back() == '\t') f.emplace_back();
    if (!f.empty() && f[0] == "MARKER_NAMES") {
      c.labels.assign(f.begin() + 1, f.end());
      while (!c.labels.empty() && c.labels.back().empty()) c.labels.pop_back();
      c.occluded.assign(c.labels.size(), 0);
    } else if (!line.empty() && std::isdigit(static_cast<unsigned char>(line[0]))) {
      ++c.rows;
      for (std::size_t m = 0; m < c.labels.size(); ++m) {
        bool occ = false;
        for (std::size_t a = 0; a < 3; ++a) {
          const std::size_t i = 2 + 3 * m + a;
          std::string v = i < f.size() ? f[i] : "";
          std::transform(v.begin(), v.end(), v.begin(),
                         [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
          occ = occ || v.empty() || v == "nan";
        }
        if (occ) ++c.occluded[m];
      }
    }
  }
  return c;
}

}  // namespace hand_ik::test
