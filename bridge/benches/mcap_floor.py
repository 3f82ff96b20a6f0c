"""How small can a run's recording get without losing a bit? (issue 19: run.mcap <= 50 MB.)

Reads every message of a run.mcap and compresses each channel's payloads as one stream:
  raw   the CDR payloads as recorded (what an uncompressed MCAP holds, less framing);
  z1    zstd level 1, interleaved as recorded (what our chunks do);
  z19   zstd level 19, interleaved;
  shuf  byte-shuffled (Blosc-style: byte k of every f64 of every message together) + zstd 19;
  xor   each f64 XOR the previous message's (Gorilla-style) + shuffle + zstd 19.
The last two are not MCAP encodings any reader understands (Foxglove, the ros2msg decoders):
they bound what a custom lossless encoding could reach. Usage: bash bridge/benches/mcap_floor.sh
"""
import sys, zstandard, numpy as np
from mcap.reader import make_reader
chans = {}
with open(sys.argv[1], 'rb') as f:
    for sch, ch, m in make_reader(f).iter_messages():
        chans.setdefault(ch.topic, []).append(m.data)
def z(b, lvl=3): return len(zstandard.ZstdCompressor(level=lvl).compress(b))
tot = dict(raw=0, z1=0, z19=0, shuf=0, xor=0)
for t, msgs in sorted(chans.items()):
    L = len(msgs[0]); same = all(len(m) == L for m in msgs)
    raw = b''.join(msgs)
    r = dict(raw=len(raw), z1=z(raw, 1), z19=z(raw, 19))
    if same and L % 8 == 4:  # CDR: 4-byte encapsulation header, then 8-byte aligned fields
        a = np.frombuffer(b''.join(m[4:] for m in msgs), dtype=np.uint8).reshape(len(msgs), (L - 4) // 8, 8)
        shuf = np.ascontiguousarray(a.transpose(2, 1, 0)).tobytes()
        u = a.view('<u8').reshape(len(msgs), -1)
        x = np.vstack([u[:1], u[1:] ^ u[:-1]]).view(np.uint8).reshape(a.shape)
        xs = np.ascontiguousarray(x.transpose(2, 1, 0)).tobytes()
        r.update(shuf=z(shuf, 19), xor=z(xs, 19))
    else:
        r.update(shuf=r['z19'], xor=r['z19'])
    for k in tot: tot[k] += r[k]
    print(f"{t:28s} n={len(msgs):6d} L={L:5d} " + ' '.join(f"{k}={v/1e6:7.2f}" for k, v in r.items()))
print(f"{'total (MB)':28s} {'':15s}" + ' '.join(f"{k}={v/1e6:7.2f}" for k, v in tot.items()))
