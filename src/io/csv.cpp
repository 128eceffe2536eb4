#include "csv.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <system_error>

#include "vinsm/core/error.h"

namespace vinsm::csv {
namespace {

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r'; }

std::string_view Trim(std::string_view s) {
  while (!s.empty() && IsBlank(s.front())) s.remove_prefix(1);
  while (!s.empty() && IsBlank(s.back())) s.remove_suffix(1);
  return s;
}

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

}  // namespace

std::string ReadFile(const std::string& path, const char* what) {
  const std::unique_ptr<std::FILE, FileCloser> file(std::fopen(path.c_str(), "rb"));
  if (!file) throw Error(std::string(what) + ": cannot open '" + path + "'");
  std::string text;
  // One read straight into the buffer when the size is known; growing reads after that cover
  // files whose size cannot be told in advance (pipes) or that grew meanwhile.
  if (std::fseek(file.get(), 0, SEEK_END) == 0) {
    const long size = std::ftell(file.get());
    std::rewind(file.get());
    if (size > 0) {
      text.resize(static_cast<std::size_t>(size));
      text.resize(std::fread(text.data(), 1, text.size(), file.get()));
    }
  }
  char chunk[1 << 14];
  std::size_t n = 0;
  while ((n = std::fread(chunk, 1, sizeof(chunk), file.get())) > 0) text.append(chunk, n);
  if (std::ferror(file.get())) throw Error(std::string(what) + ": read error on '" + path + "'");
  return text;
}

std::size_t CountLines(std::string_view text) {
  std::size_t n = 1;
  const char* p = text.data();
  const char* end = p + text.size();
  while ((p = static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(end - p))))) {
    ++n;
    ++p;
  }
  return n;
}

bool LineReader::Next(std::string_view* line) {
  while (pos_ < text_.size()) {
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    std::string_view raw = text_.substr(pos_, end - pos_);
    pos_ = end + 1;
    ++line_number_;
    raw = Trim(raw);
    if (raw.empty() || raw.front() == '#') continue;
    *line = raw;
    return true;
  }
  return false;
}

void Split(std::string_view line, char sep, std::vector<std::string_view>* fields) {
  fields->clear();
  std::size_t start = 0;
  while (true) {
    const std::size_t end = line.find(sep, start);
    if (end == std::string_view::npos) {
      fields->push_back(Trim(line.substr(start)));
      return;
    }
    fields->push_back(Trim(line.substr(start, end - start)));
    start = end + 1;
  }
}

void SplitWhitespace(std::string_view line, std::vector<std::string_view>* fields) {
  fields->clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsBlank(line[i])) ++i;
    if (i == line.size()) break;
    const std::size_t start = i;
    while (i < line.size() && !IsBlank(line[i])) ++i;
    fields->push_back(line.substr(start, i - start));
  }
}

bool ParseInt64(std::string_view s, std::int64_t* value) {
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, *value);
  return ec == std::errc() && ptr == end;
}

bool ParseDouble(std::string_view s, double* value) {
  // from_chars rejects a leading '+', which some writers emit.
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, *value);
  return ec == std::errc() && ptr == end;
}

RowStatus ParseStampedRow(const std::vector<std::string_view>& fields, std::int64_t* t_ns,
                          double* values, std::size_t num_values, std::size_t* bad_field) {
  if (fields.size() < num_values + 1) return RowStatus::kTruncated;
  if (fields.size() > num_values + 1) return RowStatus::kExtraFields;
  if (!ParseInt64(fields[0], t_ns)) {
    *bad_field = 0;
    return RowStatus::kBadNumber;
  }
  for (std::size_t i = 0; i < num_values; ++i) {
    if (!ParseDouble(fields[i + 1], &values[i])) {
      *bad_field = i + 1;
      return RowStatus::kBadNumber;
    }
    if (!std::isfinite(values[i])) {
      *bad_field = i + 1;
      return RowStatus::kNonFinite;
    }
  }
  return RowStatus::kOk;
}

const char* RowStatusKind(RowStatus status) {
  switch (status) {
    case RowStatus::kTruncated:
      return "truncated_row";
    case RowStatus::kExtraFields:
      return "extra_fields";
    case RowStatus::kBadNumber:
      return "bad_number";
    case RowStatus::kNonFinite:
      return "non_finite";
    case RowStatus::kOk:
      break;
  }
  return "ok";
}

std::string Where(const std::string& path, std::size_t line) {
  return path + ":" + std::to_string(line) + ": ";
}

}  // namespace vinsm::csv
