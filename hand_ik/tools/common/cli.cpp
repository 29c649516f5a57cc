#include "common/cli.hpp"

#include <cerrno>
#include <cstdlib>
#include <sstream>

namespace hand_ik::tools {

ArgParser::ArgParser(std::string program, std::string synopsis, std::string description)
    : program_(std::move(program)),
      synopsis_(std::move(synopsis)),
      description_(std::move(description)) {}

void ArgParser::addOption(const std::string& name, const std::string& value_name,
                          const std::string& help, const std::string& default_value,
                          bool required) {
  options_.push_back({name, value_name, help, default_value, required, false});
}

void ArgParser::addListOption(const std::string& name, const std::string& value_name,
                              const std::string& help, const std::string& default_value) {
  options_.push_back({name, value_name, help, default_value, false, false, true});
}

void ArgParser::store(const Option& o, const std::string& given, const std::string& value) {
  const auto it = values_.find(o.name);
  if (it == values_.end()) {
    values_[o.name] = value;
  } else if (o.is_list) {
    it->second += "," + value;
  } else {
    const std::string name = "--" + o.name;
    throw UsageError("option '" + name + "'" + (given == name ? "" : " ('" + given + "')") +
                     " given twice (give it once)");
  }
}

void ArgParser::addFlag(const std::string& name, const std::string& help) {
  options_.push_back({name, "", help, "", false, true});
}

void ArgParser::addShort(char letter, const std::string& name) {
  (void)find(name);
  short_names_[letter] = name;
}

void ArgParser::addPositional(const std::string& name, const std::string& help, bool required) {
  positionals_.push_back({name, "", help, "", required, false});
}

const ArgParser::Option& ArgParser::find(const std::string& name) const {
  for (const Option& o : options_) {
    if (o.name == name) return o;
  }
  for (const Option& o : positionals_) {
    if (o.name == name) return o;
  }
  throw std::logic_error(program_ + ": no option '" + name + "' was declared");
}

bool ArgParser::parse(int argc, const char* const* argv, std::ostream& out) {
  std::size_t next_positional = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      out << help();
      return false;
    }
    if (arg.size() > 2 && arg.compare(0, 2, "--") == 0) {
      std::string name = arg.substr(2);
      std::string value;
      bool has_value = false;
      const std::size_t eq = name.find('=');
      if (eq != std::string::npos) {
        value = name.substr(eq + 1);
        name = name.substr(0, eq);
        has_value = true;
      }
      const Option* opt = nullptr;
      for (const Option& o : options_) {
        if (o.name == name) opt = &o;
      }
      if (opt == nullptr) throw UsageError("unknown option '--" + name + "' (see --help)");
      if (opt->is_flag) {
        if (has_value) throw UsageError("option '--" + name + "' takes no value");
        store(*opt, "--" + name, "1");
        continue;
      }
      if (!has_value) {
        if (i + 1 >= argc) throw UsageError("option '--" + name + "' needs a value");
        value = argv[++i];
      }
      store(*opt, "--" + name, value);
      continue;
    }
    if (arg.size() == 2 && arg[0] == '-' && arg[1] != '-') {
      const auto alias = short_names_.find(arg[1]);
      if (alias == short_names_.end())
        throw UsageError("unknown option '" + arg + "' (see --help)");
      if (i + 1 >= argc) throw UsageError("option '" + arg + "' needs a value");
      store(find(alias->second), arg, argv[++i]);
      continue;
    }
    if (next_positional >= positionals_.size()) {
      throw UsageError("unexpected argument '" + arg + "' (see --help)");
    }
    values_[positionals_[next_positional++].name] = arg;
  }
  for (const Option& o : positionals_) {
    if (o.required && !values_.count(o.name)) {
      throw UsageError("missing argument " + o.name + " (see --help)");
    }
  }
  for (const Option& o : options_) {
    if (values_.count(o.name)) continue;
    if (o.required) throw UsageError("missing option '--" + o.name + "' (see --help)");
    if (!o.default_value.empty()) values_[o.name] = o.default_value;
  }
  return true;
}

bool ArgParser::has(const std::string& name) const {
  (void)find(name);
  return values_.count(name) > 0;
}

const std::string& ArgParser::value(const std::string& name) const {
  (void)find(name);
  const auto it = values_.find(name);
  if (it == values_.end()) throw UsageError("option '--" + name + "' was not given");
  return it->second;
}

namespace {

/// `text`, all of it, as a double (strtod's syntax); false if it is not one.
bool wholeNumber(const std::string& text, double& d) {
  char* end = nullptr;
  errno = 0;
  d = std::strtod(text.c_str(), &end);
  return !text.empty() && end == text.c_str() + text.size() && errno == 0;
}

}  // namespace

double ArgParser::number(const std::string& name) const {
  const std::string& v = value(name);
  double d = 0.0;
  if (!wholeNumber(v, d)) {
    throw UsageError("option '--" + name + "' needs a number, got '" + v + "'");
  }
  return d;
}

std::pair<double, double> ArgParser::range(const std::string& name) const {
  const std::string& v = value(name);
  const auto comma = v.find(',');
  std::pair<double, double> r{0.0, 0.0};
  if (comma == std::string::npos || !wholeNumber(v.substr(0, comma), r.first) ||
      !wholeNumber(v.substr(comma + 1), r.second)) {
    throw UsageError("option '--" + name + "' must be MIN,MAX, got '" + v + "'");
  }
  return r;
}

long ArgParser::integer(const std::string& name) const {
  const std::string& v = value(name);
  char* end = nullptr;
  errno = 0;
  const long n = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || end != v.c_str() + v.size() || errno != 0) {
    throw UsageError("option '--" + name + "' needs an integer, got '" + v + "'");
  }
  return n;
}

bool ArgParser::flag(const std::string& name) const {
  (void)find(name);
  return values_.count(name) > 0;
}

std::string ArgParser::help() const {
  std::ostringstream s;
  s << "Usage: " << program_ << " " << synopsis_ << "\n\n" << description_ << "\n";
  if (!positionals_.empty()) {
    s << "\nArguments:\n";
    for (const Option& o : positionals_) {
      s << "  " << o.name << (o.required ? "" : " (optional)") << "\n      " << o.help << "\n";
    }
  }
  s << "\nOptions:\n  -h, --help\n      print this help and exit\n";
  for (const Option& o : options_) {
    s << "  ";
    for (const auto& [letter, long_name] : short_names_) {
      if (long_name == o.name) s << "-" << letter << ", ";
    }
    s << "--" << o.name;
    if (!o.is_flag) s << " " << o.value_name;
    s << "\n      " << o.help;
    if (!o.default_value.empty()) s << " [default: " << o.default_value << "]";
    if (o.required) s << " (required)";
    if (o.is_list) s << " (may be given more than once)";
    s << "\n";
  }
  if (!epilog_.empty()) s << "\n" << epilog_ << "\n";
  return s.str();
}

}  // namespace hand_ik::tools
