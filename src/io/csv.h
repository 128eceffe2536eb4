#pragma once

// Private line/field reader shared by the io readers (ASL CSVs, trajectory files). Parses a whole
// file held in memory with std::from_chars: no iostream per field, no allocation per line.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace vinsm::csv {

/// Reads a whole file into memory. Throws vinsm::Error "<what>: cannot open '<path>'" when the
/// file is missing or unreadable.
std::string ReadFile(const std::string& path, const char* what);

/// Number of '\n' in `text` plus one: an upper bound on the number of rows (for reserve()).
std::size_t CountLines(std::string_view text);

/// Iterates over the lines of a text, dropping LF / CRLF endings, skipping blank lines and lines
/// whose first non-blank character is '#'.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  /// Stores the next data line in `line`; false at the end of the text.
  bool Next(std::string_view* line);
  /// 1-based number of the line last returned by Next().
  std::size_t line_number() const { return line_number_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t line_number_ = 0;
};

/// Splits `line` at every `sep`, trimming spaces and tabs around each field. `fields` is cleared
/// and refilled (callers reuse it across lines); views point into `line`.
void Split(std::string_view line, char sep, std::vector<std::string_view>* fields);
/// Splits `line` at runs of spaces/tabs (TUM / KITTI style).
void SplitWhitespace(std::string_view line, std::vector<std::string_view>* fields);

/// Parses the whole field as a base-10 integer (optional leading '-'). False on any other text.
bool ParseInt64(std::string_view s, std::int64_t* value);
/// Parses the whole field as a double (optional leading '+' or '-'); "nan"/"inf" parse, so
/// callers check std::isfinite. False on any other text.
bool ParseDouble(std::string_view s, double* value);

/// Outcome of parsing a row of numbers.
enum class RowStatus { kOk, kTruncated, kExtraFields, kBadNumber, kNonFinite };

/// Parses a row of exactly `values.size()` fields, field 0 an int64 stamp and the rest doubles.
/// `bad_field` receives the 0-based index of the offending field for kBadNumber / kNonFinite.
RowStatus ParseStampedRow(const std::vector<std::string_view>& fields, std::int64_t* t_ns,
                          double* values, std::size_t num_values, std::size_t* bad_field);

/// The Diagnostics kind for a failed status ("truncated_row", "extra_fields", "bad_number",
/// "non_finite").
const char* RowStatusKind(RowStatus status);

/// "path:line: " prefix of a warning.
std::string Where(const std::string& path, std::size_t line);

}  // namespace vinsm::csv
