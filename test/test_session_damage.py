# Copyright 2025 stickslip_ros contributors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Every reader of a session refuses a damaged file with the same line, or reads it with --recover.

One flipped byte in a finalized session: inside a chunk's compressed records, in the message
index records between two chunks (only the data section CRC covers them), in the data section
CRC itself, or in the summary.  ``stickslip info``, ``stickslip resim``, ``replay --rate max``,
``replay --resim`` and ``replay --foxglove`` must each exit 2 with the one line written out
here; with ``--recover`` replay plays the intact chunks and resim compares them, naming what
was skipped.  Offsets come from mcap's own reader (chunk index, footer), and the messages of
each chunk from its stream reader on the intact file.
"""

import struct
import subprocess
import sys

from mcap.records import Message, MessageIndex
from mcap.stream_reader import StreamReader
import pytest
from session_files import chunk_indexes, rewrite_session
from stickslip_ros.core import Impulse, Parameters, simulate, Stop
from stickslip_ros.sessions.batch_session import write_session
from stickslip_ros.sessions.resim import resimulate
from stickslip_ros.studies.cli import main as stickslip
from test_session_recovery import flip

HINT = 'the intact chunks can be read with recover=True (CLI: --recover)'
TIMEOUT = 120.0             # hang guard of a child (a replay that would serve forever)
FOOTER = struct.Struct('<BQQQI')     # opcode, length, summary start, summary offset start, crc


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    """Return (path, bytes, chunk index, messages per chunk) of a re-simulable session."""
    folder = tmp_path_factory.mktemp('damage')
    batch = folder / 'batch.mcap'
    write_session(batch, simulate(Parameters.paper(law='II'), 400.0, dt=0.1, disturbances=[
        Stop(tau=150.0), Impulse(tau=260.0, d_xi1_dot=0.0, d_xi2_dot=0.3)]))
    path = folder / 'session.mcap'
    rewrite_session(batch, path, chunk_size=16 * 1024)
    chunks = chunk_indexes(path)
    per_chunk, n = [], 0
    with open(path, 'rb') as f:
        for record in StreamReader(f, skip_magic=False).records:
            if isinstance(record, Message):
                n += 1
            elif isinstance(record, MessageIndex) and n:
                per_chunk.append(n)
                n = 0
    assert len(chunks) == len(per_chunk) >= 8
    assert resimulate(path).ok
    return path, path.read_bytes(), chunks, per_chunk


def damage_offsets(data, chunks):
    """Return where to flip a byte: name -> (offset, the line every reader must give)."""
    chunk, following = chunks[len(chunks) // 2], chunks[len(chunks) // 2 + 1]
    end = chunk.chunk_start_offset + chunk.chunk_length
    assert following.chunk_start_offset - end > 40          # its message index records
    _, _, summary_start, _, _ = FOOTER.unpack_from(data, len(data) - 8 - FOOTER.size)
    crc_mismatch = f'data section CRC mismatch: file is corrupt; {HINT}'
    return {
        'chunk records': (end - chunk.compressed_size // 2,
                          f'chunk at offset {chunk.chunk_start_offset} is corrupt: '),
        'message index': (end + 20, crc_mismatch),
        # DataEnd (opcode, length, CRC) ends where the summary starts
        'data section CRC': (summary_start - 2, crc_mismatch),
        'summary': (len(data) - 60, f'summary CRC mismatch: file is corrupt; {HINT}'),
    }


def child(*args):
    """Run ``python -m stickslip_ros.ros.replay ARGS``; return (rc, stdout, stderr)."""
    proc = subprocess.run([sys.executable, '-m', 'stickslip_ros.ros.replay', *map(str, args)],
                          capture_output=True, text=True, timeout=TIMEOUT)
    return proc.returncode, proc.stdout, proc.stderr


def the_error(err, prog):
    """Return the text after '<prog>: error: ' of a stderr that is that one line."""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'{prog}: error: '), err
    return lines[0][len(f'{prog}: error: '):]


@pytest.mark.parametrize('where', ['chunk records', 'message index', 'data section CRC',
                                   'summary'])
def test_every_reader_refuses_a_flipped_byte_with_the_same_line(
        session, tmp_path, capsys, where):
    source, data, chunks, _ = session
    offset, line = damage_offsets(data, chunks)[where]
    path = tmp_path / 'damaged.mcap'
    path.write_bytes(flip(data, offset))
    expected = f'{path}: {line}'
    texts = []
    for command in ('info', 'resim'):
        assert stickslip([command, str(path)]) == 2, command
        out, err = capsys.readouterr()
        assert out == ''
        texts.append(the_error(err, 'stickslip'))
    for options in (['--rate', 'max'], ['--resim'], ['--foxglove', '--foxglove-port', '0']):
        rc, out, err = child(path, *options)
        assert rc == 2, (options, out, err)
        texts.append(the_error(err, 'replay'))
    assert all(t.startswith(expected) and t.endswith(HINT) for t in texts), texts
    assert len(set(texts)) == 1, texts


def test_with_recover_the_intact_chunks_are_replayed_and_the_skipped_one_named(
        session, tmp_path):
    source, data, chunks, per_chunk = session
    k = len(chunks) // 2
    offset, _ = damage_offsets(data, chunks)['chunk records']
    path = tmp_path / 'damaged.mcap'
    path.write_bytes(flip(data, offset))
    rc, out, err = child(path, '--recover', '--rate', 'max')
    assert rc == 0, err
    (warning,) = [line for line in err.splitlines() if line.startswith('replay: warning:')]
    assert f'chunk at offset {chunks[k].chunk_start_offset} (' in warning
    assert 'skipped 1 damaged chunk(s)' in warning
    assert f'replayed {sum(per_chunk) - per_chunk[k]} messages' in err + out
    # Re-simulation compares the intact chunks, names the lost one, and fails for the hole.
    report = resimulate(path, recover=True)
    assert not report.ok and not report.complete
    assert any(f'chunk at offset {chunks[k].chunk_start_offset} (' in note
               and 'the ticks in it are not in the file' in note for note in report.notes)
    assert report.samples > 0 and report.max_deviation <= 1e-12


@pytest.mark.parametrize('where, says', [
    ('message index', 'data section CRC mismatch outside the chunks'),
    ('data section CRC', 'data section CRC mismatch outside the chunks'),
    ('summary', 'summary unusable'),
])
def test_with_recover_damage_outside_the_chunks_costs_no_message(
        session, tmp_path, capsys, where, says):
    source, data, chunks, per_chunk = session
    offset, _ = damage_offsets(data, chunks)[where]
    path = tmp_path / 'damaged.mcap'
    path.write_bytes(flip(data, offset))
    rc, out, err = child(path, '--recover', '--rate', 'max')
    assert rc == 0, err
    (warning,) = [line for line in err.splitlines() if line.startswith('replay: warning:')]
    assert says in warning and 'skipped' not in warning
    assert f'replayed {sum(per_chunk)} messages' in err + out
    assert stickslip(['resim', '--recover', str(path)]) == 0
    out, err = capsys.readouterr()
    assert 'result: OK' in out and says in out and err == ''
