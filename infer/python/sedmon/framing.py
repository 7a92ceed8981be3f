"""The wire framing: protobuf's delimited form, a varint32 length then the message (infer/wire/include/sedmon/frame_codec.h).
decode_frame is a pure function over bytes, like the C++ decoder: it never touches a socket."""

from typing import Tuple, Union

from google.protobuf.message import Message

MAX_FRAME_BYTES = 1 << 20  # infer/wire/include/sedmon/limits.h kMaxFrameBytes
GOOD, NEED_MORE, BAD = "good", "need-more", "bad"


def encode_varint32(value: int) -> bytes:
    out = bytearray()
    while value >= 0x80:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def encode_frame(message: Message) -> bytes:
    payload = message.SerializeToString()
    if len(payload) > MAX_FRAME_BYTES:
        raise ValueError("message of %d bytes exceeds the %d-byte frame limit" % (len(payload), MAX_FRAME_BYTES))
    return encode_varint32(len(payload)) + payload


def decode_frame(buf: Union[bytes, bytearray],
                 max_frame_bytes: int = MAX_FRAME_BYTES) -> Tuple[str, Union[bytes, str, None], int]:
    """Returns (GOOD, payload, consumed), (NEED_MORE, None, 0) or (BAD, error, 0)."""
    length = 0
    header = 0
    for i in range(5):
        if i >= len(buf):
            return NEED_MORE, None, 0
        byte = buf[i]
        if i == 4 and byte & 0xF0:
            return BAD, "frame length is not a varint32", 0
        length |= (byte & 0x7F) << (7 * i)
        if not byte & 0x80:
            header = i + 1
            break
    if length > max_frame_bytes:
        return BAD, "frame length %d exceeds the maximum of %d bytes" % (length, max_frame_bytes), 0
    if len(buf) - header < length:
        return NEED_MORE, None, 0
    return GOOD, bytes(buf[header:header + length]), header + length
