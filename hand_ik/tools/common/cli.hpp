#pragma once
/// A small command-line parser for the hand_ik tools: `--name value`, `--name=value`,
/// flags, positionals, and a generated `--help`.
///
///   hand_ik::tools::ArgParser args("hand_ik_import", "INPUT [-o OUTPUT.bag]", "Converts ...");
///   args.addOption("frame-id", "ID", "header.frame_id of the markers", "mocap");
///   args.addFlag("quiet", "no progress output");
///   args.addPositional("input", "the .tsv or .csv file");
///   if (!args.parse(argc, argv, std::cout)) return 0;   // --help was printed
///   const std::string frame = args.value("frame-id");

#include <map>
#include <ostream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace hand_ik::tools {

/// Bad command line; the message names the option.
class UsageError : public std::runtime_error {
 public:
  explicit UsageError(const std::string& message) : std::runtime_error(message) {}
};

class ArgParser {
 public:
  ArgParser(std::string program, std::string synopsis, std::string description);

  /// `--name VALUE`; `default_value` empty and `required` false means "unset".
  void addOption(const std::string& name, const std::string& value_name, const std::string& help,
                 const std::string& default_value = "", bool required = false);
  /// `--name LIST`: a comma-separated list that may be given more than once (the lists are
  /// joined in order). Any other option given twice is a usage error.
  void addListOption(const std::string& name, const std::string& value_name,
                     const std::string& help, const std::string& default_value = "");
  /// `-x VALUE` as a short form of the option `name` (declared before).
  void addShort(char letter, const std::string& name);
  void addFlag(const std::string& name, const std::string& help);
  void addPositional(const std::string& name, const std::string& help, bool required = true);
  /// Free text appended to --help (examples, notes).
  void setEpilog(std::string epilog) { epilog_ = std::move(epilog); }

  /// Parses; returns false (after printing help to `out`) on -h/--help. Throws UsageError.
  bool parse(int argc, const char* const* argv, std::ostream& out);

  [[nodiscard]] bool has(const std::string& name) const;  ///< given or defaulted
  [[nodiscard]] const std::string& value(const std::string& name) const;
  [[nodiscard]] double number(const std::string& name) const;
  [[nodiscard]] long integer(const std::string& name) const;
  /// `MIN,MAX`: two numbers separated by a comma (not checked for MIN <= MAX).
  [[nodiscard]] std::pair<double, double> range(const std::string& name) const;
  [[nodiscard]] bool flag(const std::string& name) const;
  [[nodiscard]] std::string help() const;

 private:
  struct Option {
    std::string name, value_name, help, default_value;
    bool required{false};
    bool is_flag{false};
    bool is_list{false};
  };
  /// Records option `o`'s value from the command line (`given` as typed: --name or -x).
  void store(const Option& o, const std::string& given, const std::string& value);
  const Option& find(const std::string& name) const;
  std::string program_, synopsis_, description_, epilog_;
  std::vector<Option> options_;
  std::vector<Option> positionals_;
  std::map<std::string, std::string> values_;
  std::map<char, std::string> short_names_;
};

}  // namespace hand_ik::tools
