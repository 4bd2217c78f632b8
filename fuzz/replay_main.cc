// Stand-in for libFuzzer's main in the normal (gcc) build: runs LLVMFuzzerTestOneInput on every
// file given (folders are read recursively, in sorted order), then on -mutations=N inputs made
// from those files by deterministic mutations (fixed-seed splitmix64: bit flips, byte and
// boundary-value writes, erased, inserted and duplicated ranges, truncation, splices of two
// seeds, and decimal numbers replaced by extreme ones). A crash or an escaping exception fails
// the run; the exit code is 0 otherwise. The real fuzzing is the libFuzzer build
// (GRCPOSE_BUILD_FUZZ, scripts/fuzz.sh).

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace {

namespace fs = std::filesystem;

constexpr size_t kMaxInputSize = 1 << 16;

class SplitMix64 {
 public:
  explicit SplitMix64(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  size_t Below(size_t n) { return n == 0 ? 0 : static_cast<size_t>(Next() % n); }

 private:
  uint64_t state_;
};

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void Collect(const fs::path& path, std::vector<fs::path>* files) {
  if (fs::is_directory(path)) {
    std::vector<fs::path> entries;
    for (const auto& e : fs::directory_iterator(path)) entries.push_back(e.path());
    std::sort(entries.begin(), entries.end());
    for (const fs::path& e : entries) Collect(e, files);
  } else if (fs::is_regular_file(path)) {
    files->push_back(path);
  }
}

void Run(const std::string& input) {
  LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(input.data()), input.size());
}

// Replaces a run of decimal digits by an extreme value.
void MutateNumber(std::string& s, SplitMix64& rng) {
  static const char* const kValues[] = {"0",
                                        "-1",
                                        "999999999999",
                                        "4294967296",
                                        "2147483648",
                                        "nan",
                                        "inf",
                                        "1e308",
                                        "-1e308",
                                        "1e-320",
                                        "65535",
                                        "65536",
                                        "18446744073709551616"};
  std::vector<size_t> starts;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] >= '0' && s[i] <= '9' && (i == 0 || s[i - 1] < '0' || s[i - 1] > '9')) {
      starts.push_back(i);
    }
  }
  if (starts.empty()) return;
  const size_t begin = starts[rng.Below(starts.size())];
  size_t end = begin;
  while (end < s.size() && s[end] >= '0' && s[end] <= '9') ++end;
  s.replace(begin, end - begin, kValues[rng.Below(std::size(kValues))]);
}

std::string Mutate(const std::vector<std::string>& seeds, SplitMix64& rng) {
  std::string s = seeds[rng.Below(seeds.size())];
  const int steps = 1 + static_cast<int>(rng.Below(4));
  for (int step = 0; step < steps; ++step) {
    const size_t n = s.size();
    switch (rng.Below(9)) {
      case 0:
        if (n > 0) s[rng.Below(n)] ^= static_cast<char>(1u << rng.Below(8));
        break;
      case 1:
        if (n > 0) s[rng.Below(n)] = static_cast<char>(rng.Next());
        break;
      case 2:
        if (n > 0) {
          static const unsigned char kBytes[] = {0x00, 0xFF, 0x7F, 0x80, 0x01, 0xFE};
          s[rng.Below(n)] = static_cast<char>(kBytes[rng.Below(sizeof(kBytes))]);
        }
        break;
      case 3:
        if (n > 0) {
          const size_t at = rng.Below(n);
          s.erase(at, 1 + rng.Below(std::min<size_t>(n - at, 64)));
        }
        break;
      case 4: {
        std::string bytes(1 + rng.Below(16), '\0');
        for (char& c : bytes) c = static_cast<char>(rng.Next());
        s.insert(rng.Below(n + 1), bytes);
        break;
      }
      case 5:
        if (n > 0) {
          const size_t at = rng.Below(n);
          const std::string range = s.substr(at, 1 + rng.Below(std::min<size_t>(n - at, 256)));
          s.insert(rng.Below(n + 1), range);
        }
        break;
      case 6:
        s.resize(rng.Below(n + 1));
        break;
      case 7: {
        const std::string& other = seeds[rng.Below(seeds.size())];
        s = s.substr(0, rng.Below(n + 1)) + other.substr(rng.Below(other.size() + 1));
        break;
      }
      default:
        MutateNumber(s, rng);
        break;
    }
    if (s.size() > kMaxInputSize) s.resize(kMaxInputSize);
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  long mutations = 0;
  std::vector<fs::path> files;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.rfind("-mutations=", 0) == 0) {
      mutations = std::stol(arg.substr(11));
    } else {
      Collect(arg, &files);
    }
  }
  if (files.empty()) {
    std::fprintf(stderr, "usage: %s [-mutations=N] CORPUS_DIR_OR_FILE...\n", argv[0]);
    return 2;
  }
  std::vector<std::string> seeds;
  for (const fs::path& f : files) {
    seeds.push_back(ReadFile(f));
    Run(seeds.back());
  }
  SplitMix64 rng(0x6772637030736531ull);
  for (long i = 0; i < mutations; ++i) Run(Mutate(seeds, rng));
  std::printf("replayed %zu corpus files and %ld mutations\n", files.size(), mutations);
  return 0;
}
