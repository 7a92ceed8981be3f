#pragma once
// The rows of face F in OpenFace's output, one definition for sed_stream (tools/live/csv_rows.h)
// and the corpus reader (train/corpus/include/sedmon/stream_csv.h), so that `train_sed predict
// --face-id F` reproduces sed_stream's session of that face (`--per-face`, docs/daemon.md):
//   - OpenFace run on several people (FaceLandmarkVidMulti) writes one row per face and frame,
//     each with its `face_id`; a file without the column is one person, face 0;
//   - a row is face F's sample when its `success` is not 0 and its `face_id` is F; a row of
//     another face is no sample of F (counted as another face's), a row with success 0 is no
//     sample of any face (counted as no face).
// Thread-safety: constants and pure functions.

namespace sed {

// The face read when none is named: OpenFace's first (and with one person only) face.
constexpr int kDefaultFaceId = 0;
// The largest face_id taken as a face: a larger or non-integer one is a bad row for a reader that
// separates faces (sed_stream --per-face), so that a corrupt field cannot open sessions at will.
constexpr int kMaxFaceId = 1023;

// Whether a row with these `success` and `face_id` fields (1 and 0 when the columns are absent)
// is a sample of face `face`.
inline bool IsRowOfFace(double success, double face_id, int face) {
  return success != 0 && face_id == face;
}

// Whether `face_id` names a face: an integer 0..kMaxFaceId.
inline bool IsFaceId(double face_id) {
  return face_id >= 0 && face_id <= kMaxFaceId && static_cast<int>(face_id) == face_id;
}

}  // namespace sed
