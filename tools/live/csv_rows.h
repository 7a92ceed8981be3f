#pragma once
// The rows of a tool's CSV as a robot sends them: a header locates the columns that
// Welcome.schema names for a stream (by name, order free, extra columns ignored), and each row
// becomes one Sample of the raw values as written, with no conversion (the daemon applies the
// model's transforms). The rules are those of the corpus parsers
// (train/corpus/include/sedmon/stream_csv.h), so a live stream gives the samples `train_sed
// predict` reads from the finished files: fields trimmed of spaces, an empty field is a missing
// value where the tool leaves fields empty (OpenFace, robot), OpenFace rows with success 0 or
// another face_id than RowFormat::face give no sample (sedmon/face_rows.h, the rule of `predict
// --face-id`), a row with every value missing gives none. Pure: text in, value
// or error out. Thread-safety: values.
#include <string>
#include <string_view>
#include <vector>

#include "sedmon/face_rows.h"
#include "sedmon/sed.pb.h"
#include "sedmon/status.h"

namespace sed {

struct RowFormat {
  v1::Stream stream = v1::STREAM_UNSPECIFIED;
  char delimiter = ',';
  std::string time_column;                 // seconds
  std::vector<std::string> value_columns;  // Welcome.schema source_columns, in value order
  bool empty_is_missing = false;           // else an empty field is an error
  bool face_columns = false;               // OpenFace: success (required) and face_id (optional)
  int face = kDefaultFaceId;               // with face_columns: the face whose rows are samples
  std::vector<int> integer_max;            // per value: >= 0, an integer 0..max (sedmon/bad_rows.h)
};

// The format of `stream`'s file with the columns `schema` names: openface.csv (',', timestamp),
// opensmile.csv (';', frameTime), robot.csv (',', timestamp) and the dialog CSV (',', timestamp).
// A value that schema.values names as an integer feature (engagement_zone, looking_at_robot) must
// be an integer in its range, as the corpus reader requires (sedmon/bad_rows.h RawIntegerMax).
StatusOr<RowFormat> FormatFor(const v1::StreamSchema& schema);

class RowParser {
 public:
  struct Row {
    double t = 0;         // the row's time, also when it gives no sample
    bool sample = false;  // false: a row without a sample (no face, every value missing)
    double face_id = 0;   // OpenFace: the row's face_id field (0 without the column)
    v1::Sample value;
  };
  // Locates the columns in `header`. An error names the missing or doubled column, the number of
  // columns found and the separator (a ';' file read as ',' has one column).
  static StatusOr<RowParser> FromHeader(RowFormat format, std::string_view header);
  // One data row. An error names the column, its field number and the text found; *row is then
  // unspecified. Blank lines are the caller's to skip.
  Status Parse(std::string_view line, Row* row) const;
  const RowFormat& format() const { return format_; }

 private:
  RowFormat format_;
  int fields_ = 0;
  int time_ = -1, success_ = -1, face_id_ = -1;
  std::vector<int> values_;         // field index of each value
  std::vector<std::string> names_;  // header names, for errors
};

// OpenFace's face_id in a file's rows, for sed_stream --per-face (which opens a session per face):
// the field index of `face_id` in `header` (',' separated, a BOM dropped), or -1 when the file has
// no such column (one person: every row is face 0's, sedmon/face_rows.h).
int FaceIdField(std::string_view header);
// The face of a data row: kDefaultFaceId when field < 0; false when the row has no such field or
// it is not a face id (IsFaceId: an integer 0..kMaxFaceId), a row no face's session reads.
bool RowFaceId(std::string_view line, int field, int* face);

}  // namespace sed
