#!/usr/bin/env python3
"""Writes the generated seeds of tests/fuzz/corpus/ (docs/fuzzing.md): encoded conversations for
session and frame_codec, the heads of the real OpenFace / openSMILE / Py-Feat files, the test CSV and EAF
files, and the real ELAN 2.8 file cut to 3 annotations per tier. Crash inputs (regression_*) are
added by hand and are not touched.

    /usr/bin/python3 tests/fuzz/make_corpus.py [BUILD_DIR]     (BUILD_DIR/python/sedmon/sed_pb2.py: build/)
"""
import math
import os
import sys
import xml.etree.ElementTree as ET

root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, 'build'), 'python'))
from sedmon import sed_pb2 as pb  # noqa: E402  (generated from proto/sed.proto by the build)

C = os.path.join(root, 'tests/fuzz/corpus')
def d(name):
    p = os.path.join(C, name); os.makedirs(p, exist_ok=True); return p
def write(name, fname, data):
    if isinstance(data, str): data = data.encode()
    open(os.path.join(d(name), fname), 'wb').write(data)
def varint(n):
    out = bytearray()
    while n >= 0x80: out.append((n & 0x7f) | 0x80); n >>= 7
    out.append(n); return bytes(out)
def frame(m): b = m.SerializeToString(); return varint(len(b)) + b
WIDTH = {1: 7, 2: 22, 3: 16, 4: 3}
def hello(**kw):
    m = pb.ClientMessage(); m.hello.protocol_version = kw.get('version', 1)
    m.hello.robot_id = 'pepper-1'; m.hello.session_id = 's1'
    if 'model' in kw: m.hello.model_name = kw['model']
    if 'token' in kw: m.hello.auth_token = kw['token']
    return m
def samples(lst):
    m = pb.ClientMessage()
    for stream, t, mask in lst:
        s = m.samples.samples.add(); s.stream = stream; s.t = t
        s.values.extend([0.25 * math.sin(t + i) for i in range(WIDTH.get(stream, 3))]); s.missing_mask = mask
    return m
def end():
    m = pb.ClientMessage(); m.end.SetInParent(); return m
# --- session: whole conversations
conv = frame(hello())
t = 0.0
for k in range(12):
    conv += frame(samples([(1 + (k % 4), t, 0), (1, t + 0.05, 0b101)])); t += 0.3
write('session', 'conversation_all_streams', conv + frame(end()))
write('session', 'hello_only', frame(hello()))
write('session', 'hello_end', frame(hello()) + frame(end()))
write('session', 'samples_before_hello', frame(samples([(1, 0.1, 0)])) + frame(hello()))
write('session', 'second_hello', frame(hello()) + frame(hello()))
write('session', 'bad_version', frame(hello(version=2)))
write('session', 'model_by_kind', frame(hello(model='fake')) + frame(samples([(2, 0.0, 0), (2, 2.0, 0)])))
write('session', 'unknown_model', frame(hello(model='lstm-9000')))
write('session', 'bad_samples', frame(hello()) + frame(samples([(9, 0.1, 0), (1, float('nan'), 0), (1, 0.2, 1 << 9), (1, 0.1, 0), (1, 0.05, 0), (1, 1e6, 0)])))
write('session', 'empty_message', frame(hello()) + b'\x00' + b'\x02\xff\xff')
write('session', 'truncated_frame', frame(hello()) + b'\x10\x12')
many = [(1, 0.001 * i, 0) for i in range(40)] + [(1, 3.0, 0)]
write('session', 'many_in_one_block', frame(hello()) + frame(samples(many)) + frame(end()))
# --- frame_codec
write('frame_codec', 'hello_samples_end', frame(hello()) + frame(samples([(1, 0.1, 0)])) + frame(end()))
write('frame_codec', 'empty_frame', b'\x00')
write('frame_codec', 'two_byte_length', varint(200) + b'x' * 200)
write('frame_codec', 'non_canonical_length', b'\x83\x80\x00abc')
write('frame_codec', 'five_byte_length', b'\xff\xff\xff\xff\x0f')
write('frame_codec', 'over_limit', varint((1 << 20) + 1))
# --- CSV: slices of the real files and the test files
def head_lines(path, n):
    with open(path, 'rb') as f: return b''.join(f.readline() for _ in range(n))
real = os.path.join(root, 'tests/data/real'); csvd = os.path.join(root, 'tests/data/csv')
write('openface_csv', 'real_2x_head', head_lines(os.path.join(real, 'openface_2x_sample.csv'), 4))
for f in os.listdir(csvd):
    data = open(os.path.join(csvd, f), 'rb').read()
    for prefix, name in (('openface', 'openface_csv'), ('opensmile', 'opensmile_csv'), ('robot', 'robot_csv')):
        if f.startswith(prefix): write(name, f.replace('.csv', ''), data)
write('pyfeat_csv', 'real_head', head_lines(os.path.join(real, 'pyfeat_sample.csv'), 5))
write('pyfeat_csv', 'real_multiface_head', head_lines(os.path.join(real, 'pyfeat_multiface_sample.csv'), 7))
write('pyfeat_csv', 'small_tracking', 'frame,FaceRectX,FaceRectY,FaceRectWidth,FaceRectHeight,FaceScore,Pitch,Roll,Yaw,AU01,AU12,AU43,input,approx_time\n'
      '0,100,100,50,50,0.9,10,-30,20,0.25,0.5,0.9,v.mp4,00:00\n0,300,100,60,60,0.9,10,-30,20,0.25,0.5,0.9,"a,b.mp4",00:00\n'
      '1,,,,,,,,,,,,v.mp4,00:00\n15,305,100,60,60,0.4,,,,,,,v.mp4,00:01\n20,300,100,60,60,0.9,1,2,3,0,1,0,v.mp4,00:02\n')
write('opensmile_csv', 'real_compare_head', head_lines(os.path.join(real, 'opensmile_compare_lld_sample.csv'), 6))
write('robot_csv', 'crlf_bom', b'\xef\xbb\xbf' + open(os.path.join(csvd, 'robot_small.csv'), 'rb').read().replace(b'\n', b'\r\n'))
# --- ELAN: the test files and a trimmed real ELAN 2.8 file (3 annotations per tier)
elan = os.path.join(root, 'tests/data/elan')
for f in os.listdir(elan): write('elan', f.replace('.eaf', ''), open(os.path.join(elan, f), 'rb').read())
tree = ET.parse(os.path.join(real, 'elan_2.8_sample.eaf')); doc = tree.getroot()
keep_ids = set()
for tier in doc.findall('TIER'):
    anns = tier.findall('ANNOTATION')
    for a in anns:
        inner = a[0]
        ref = inner.get('ANNOTATION_REF')
        if len([x for x in tier.findall('ANNOTATION') if x[0].get('ANNOTATION_ID') in keep_ids]) < 3 and (ref is None or ref in keep_ids):
            keep_ids.add(inner.get('ANNOTATION_ID'))
    for a in anns:
        if a[0].get('ANNOTATION_ID') not in keep_ids: tier.remove(a)
slots = set()
for a in doc.iter('ALIGNABLE_ANNOTATION'): slots.update([a.get('TIME_SLOT_REF1'), a.get('TIME_SLOT_REF2')])
to = doc.find('TIME_ORDER')
for s in list(to):
    if s.get('TIME_SLOT_ID') not in slots: to.remove(s)
write('elan', 'real_2.8_trimmed', b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(doc))
