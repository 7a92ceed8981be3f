#include "csv_rows.h"

#include <cmath>

#include "sedmon/bad_rows.h"
#include "sedmon/csv_lexer.h"
#include "sedmon/features.h"

namespace sed {
namespace {

// The corpus reader's rules (sedmon/csv_lexer.h), so that a live row means what it does offline.
std::vector<std::string_view> Split(std::string_view line, char delimiter) {
  std::vector<std::string_view> fields;
  SplitCsvLine(line, CsvDialect{delimiter, /*quotes=*/false}, &fields);
  return fields;
}

bool ParseDouble(std::string_view text, double* v) {
  return ParseCsvNumber(text, v) && std::isfinite(*v);
}

}  // namespace

StatusOr<RowFormat> FormatFor(const v1::StreamSchema& schema) {
  RowFormat f;
  f.stream = schema.stream();
  f.value_columns.assign(schema.source_columns().begin(), schema.source_columns().end());
  f.time_column = "timestamp";
  switch (schema.stream()) {
    case v1::STREAM_OPENFACE:
      f.empty_is_missing = true;
      f.face_columns = true;
      break;
    case v1::STREAM_OPENSMILE:
      f.delimiter = ';';
      f.time_column = "frameTime";
      break;
    case v1::STREAM_ROBOT:
      f.empty_is_missing = true;
      break;
    case v1::STREAM_DIALOG:
      break;
    default:
      return Status::InvalidArgument("the daemon's Welcome.schema has an unknown stream " +
                                     std::to_string(static_cast<int>(schema.stream())));
  }
  f.integer_max.assign(f.value_columns.size(), -1);
  for (int i = 0; i < schema.values_size() && i < static_cast<int>(f.integer_max.size()); ++i) {
    const auto& names = RawFeatureNames();
    for (int feature = 0; feature < kNumRawFeatures; ++feature) {
      if (names[feature] == schema.values(i)) f.integer_max[i] = RawIntegerMax(feature);
    }
  }
  if (f.value_columns.empty() || f.value_columns.size() > 64) {
    return Status::InvalidArgument("the daemon's Welcome.schema names " +
                                   std::to_string(f.value_columns.size()) +
                                   " source columns for stream " + v1::Stream_Name(f.stream));
  }
  return f;
}

StatusOr<RowParser> RowParser::FromHeader(RowFormat format, std::string_view header) {
  RowParser p;
  // A UTF-8 byte order mark before the first name (a file saved by a spreadsheet).
  for (std::string_view name : Split(StripUtf8Bom(header), format.delimiter)) {
    p.names_.emplace_back(name);
  }
  p.fields_ = static_cast<int>(p.names_.size());
  auto find = [&](const std::string& name, bool required, int* index) -> Status {
    *index = -1;
    for (int i = 0; i < p.fields_; ++i) {
      if (p.names_[i] != name) continue;
      if (*index >= 0) return Status::InvalidArgument("column '" + name + "' appears twice");
      *index = i;
    }
    if (*index < 0 && required) {
      return Status::InvalidArgument("missing column '" + name + "' in the header (" +
                                     std::to_string(p.fields_) + " columns, separator '" +
                                     std::string(1, format.delimiter) + "')");
    }
    return Status::Ok();
  };
  SED_RETURN_IF_ERROR(find(format.time_column, true, &p.time_));
  if (format.face_columns) {
    SED_RETURN_IF_ERROR(find("success", true, &p.success_));
    SED_RETURN_IF_ERROR(find("face_id", false, &p.face_id_));
  }
  for (const std::string& column : format.value_columns) {
    int index;
    SED_RETURN_IF_ERROR(find(column, true, &index));
    p.values_.push_back(index);
  }
  p.format_ = std::move(format);
  return p;
}

Status RowParser::Parse(std::string_view line, Row* row) const {
  const std::vector<std::string_view> fields = Split(line, format_.delimiter);
  if (static_cast<int>(fields.size()) != fields_) {
    return Status::InvalidArgument("expected " + std::to_string(fields_) +
                                   " fields (as the header), found " +
                                   std::to_string(fields.size()));
  }
  auto number = [&](int index, double* v) -> Status {
    if (ParseDouble(fields[index], v)) return Status::Ok();
    const std::string_view text = fields[index];
    return Status::InvalidArgument(
        "column '" + names_[index] + "' (field " + std::to_string(index + 1) +
        "): expected a finite number, found " +
        (text.empty() ? std::string("an empty field") : "'" + std::string(text) + "'"));
  };
  SED_RETURN_IF_ERROR(number(time_, &row->t));
  double success = 1, face_id = 0;
  if (success_ >= 0) SED_RETURN_IF_ERROR(number(success_, &success));
  if (face_id_ >= 0) SED_RETURN_IF_ERROR(number(face_id_, &face_id));
  v1::Sample& s = row->value;
  s.Clear();
  s.set_stream(format_.stream);
  s.set_t(row->t);
  uint64_t mask = 0;
  for (size_t i = 0; i < values_.size(); ++i) {
    double v = 0;
    if (IsMissingCell(fields[values_[i]]) && format_.empty_is_missing) {
      mask |= uint64_t{1} << i;
    } else {
      SED_RETURN_IF_ERROR(number(values_[i], &v));
      if (i < format_.integer_max.size() && format_.integer_max[i] >= 0) {
        SED_RETURN_IF_ERROR(
            CheckIntegerField(names_[values_[i]], fields[values_[i]], v, format_.integer_max[i]));
      }
      if (!std::isfinite(static_cast<float>(v))) {
        return Status::InvalidArgument("column '" + names_[values_[i]] + "': '" +
                                       std::string(fields[values_[i]]) + "' does not fit a float");
      }
    }
    s.add_values(static_cast<float>(v));
  }
  s.set_missing_mask(mask);
  const uint64_t all = values_.size() == 64 ? ~uint64_t{0} : (uint64_t{1} << values_.size()) - 1;
  row->face_id = face_id;
  // Only a face file has faces: the other streams' rows are everyone's.
  row->sample =
      (!format_.face_columns || IsRowOfFace(success, face_id, format_.face)) && mask != all;
  return Status::Ok();
}

int FaceIdField(std::string_view header) {
  const std::vector<std::string_view> names = Split(StripUtf8Bom(header), ',');
  for (size_t i = 0; i < names.size(); ++i) {
    if (names[i] == "face_id") return static_cast<int>(i);
  }
  return -1;
}

bool RowFaceId(std::string_view line, int field, int* face) {
  if (field < 0) {
    *face = kDefaultFaceId;
    return true;
  }
  const std::vector<std::string_view> fields = Split(line, ',');
  double v = 0;
  if (static_cast<size_t>(field) >= fields.size() || !ParseDouble(fields[field], &v) ||
      !IsFaceId(v)) {
    return false;
  }
  *face = static_cast<int>(v);
  return true;
}

}  // namespace sed
