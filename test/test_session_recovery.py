"""
Recovery chunk by chunk: damaged, truncated, zero-filled and foreign files.

The expected messages come from mcap's own stream reader on the intact file (which chunk
holds which message), never from this package's reader.
"""

import random
import warnings

from hypothesis import given, HealthCheck, settings, strategies as st
from mcap.records import Message, MessageIndex
from mcap.stream_reader import StreamReader
import pytest
from session_files import (assert_one_line, chunk_indexes, PARAMETERS, write_foreign,
                           write_session)
from stickslip_ros.sessions import (info, load_session, SessionError, SessionReader,
                                    SessionWarning)
from stickslip_ros.studies.cli import main as stickslip


@pytest.fixture(scope='module')
def damaged_source(tmp_path_factory):
    """Return (bytes, written, chunks, per_chunk) of a finalized session of ~10 chunks."""
    path = tmp_path_factory.mktemp('recovery') / 'source.mcap'
    written = write_session(str(path), n=120, chunk_size=6 * 1024)
    chunks = chunk_indexes(path)
    with open(path, 'rb') as f:
        per_chunk, current = [], []
        for record in StreamReader(f, skip_magic=False).records:
            if isinstance(record, Message):
                current.append(record)
            elif isinstance(record, MessageIndex) and current:
                per_chunk.append(current)
                current = []
    assert len(chunks) == len(per_chunk) >= 8
    assert sum(map(len, per_chunk)) == len(written)
    return path.read_bytes(), written, chunks, per_chunk


def rows(got):
    return [(m.topic, m.log_time, m.publish_time) for m in got]


def expected_rows(written, per_chunk, lost):
    """Return the written messages minus those of the chunks numbered in ``lost``, in order."""
    out, position = [], 0
    for k, chunk in enumerate(per_chunk):
        if k not in lost:
            out.extend((t, log, pub) for t, _, log, pub in written[position:position + len(chunk)])
        position += len(chunk)
    return out


def recovered(path):
    with pytest.warns(SessionWarning) as caught:
        reader = SessionReader(path, recover=True)
    with reader:
        got = list(reader.messages())
    assert len(caught) == 1 and str(caught[0].message) == reader.warning
    return reader, got


def flip(data, offset, mask=0x5A):
    damaged = bytearray(data)
    damaged[offset] ^= mask
    return bytes(damaged)


def test_one_flipped_byte_in_each_chunk_in_turn(tmp_path, damaged_source):
    data, written, chunks, per_chunk = damaged_source
    for k, chunk in enumerate(chunks):
        path = tmp_path / f'flip{k}.mcap'
        # the middle of the compressed records: their CRC (or zstd's own check) fails
        path.write_bytes(flip(data, chunk.chunk_start_offset + chunk.chunk_length
                              - chunk.compressed_size // 2))
        with pytest.raises(SessionError) as error:
            load_session(path)
        text = assert_one_line(error, path)
        assert f'chunk at offset {chunk.chunk_start_offset} is corrupt' in text
        assert '--recover' in text
        reader, got = recovered(path)
        assert reader.finalized and reader.chunk_count == len(chunks) - 1
        assert rows(got) == expected_rows(written, per_chunk, {k})
        assert reader.message_count == len(got)
        (skipped,) = reader.skipped
        assert skipped.offset == chunk.chunk_start_offset
        assert skipped.log_time == (chunk.message_start_time, chunk.message_end_time)
        before = per_chunk[k - 1][-1].publish_time if k else None
        after = per_chunk[k + 1][0].publish_time if k + 1 < len(per_chunk) else None
        assert skipped.publish_time == (before, after)
        assert f'offset {chunk.chunk_start_offset}' in reader.warning
        counts = {c.topic: c.count for c in reader.channels}
        assert sum(counts.values()) == len(got)


def test_info_recover_reports_the_skipped_chunk_in_its_own_lines(tmp_path, damaged_source,
                                                                 capsys):
    data, written, chunks, per_chunk = damaged_source
    chunk = chunks[3]
    path = tmp_path / 'flip.mcap'
    path.write_bytes(flip(data, chunk.chunk_start_offset + chunk.chunk_length - 40))
    with pytest.raises(SessionError, match='--recover'):
        info(path)
    with warnings.catch_warnings():
        warnings.simplefilter('error')               # no Python warning on the way
        text = info(path, recover=True)
    lines = text.splitlines()
    assert [line for line in lines if line.startswith('recovered:')] == [
        next(line for line in lines if 'intact chunk(s)' in line)]
    (skip_line,) = [line for line in lines if line.startswith('skipped chunk:')]
    assert f'chunk at offset {chunk.chunk_start_offset}' in skip_line
    assert f'messages:        {len(written) - len(per_chunk[3])}' in text
    assert stickslip(['info', '--recover', str(path)]) == 0
    out, err = capsys.readouterr()
    assert err == '' and 'skipped chunk:' in out


def test_zeroed_second_half_returns_the_intact_chunks(tmp_path, damaged_source):
    data, written, chunks, per_chunk = damaged_source
    half = len(data) // 2
    path = tmp_path / 'zeros.mcap'
    path.write_bytes(data[:half] + bytes(len(data) - half))
    with pytest.raises(SessionError, match='not finalized'):
        SessionReader(path)
    reader, got = recovered(path)
    whole = {k for k, c in enumerate(chunks) if c.chunk_start_offset + c.chunk_length <= half}
    assert rows(got) == expected_rows(written, per_chunk, set(range(len(chunks))) - whole)
    assert len(got) > 0
    # The chunk the zeros begin in is reported with its time range; nothing after it.
    cut = [c for c in chunks if c.chunk_start_offset + 60 < half
           < c.chunk_start_offset + c.chunk_length]
    assert [s.offset for s in reader.skipped] == [c.chunk_start_offset for c in cut]
    for s, c in zip(reader.skipped, cut):
        assert s.log_time == (c.message_start_time, c.message_end_time)
    assert 'not finalized' in reader.warning and 'ignored' in reader.warning
    with pytest.warns(SessionWarning, match='not finalized'):
        assert load_session(path, recover=True).parameters == PARAMETERS.as_dict()


@pytest.mark.parametrize('footer', ['intact', 'zeroed'])
def test_zeros_in_the_middle_cost_only_their_chunks(tmp_path, damaged_source, footer):
    data, written, chunks, per_chunk = damaged_source
    start = chunks[2].chunk_start_offset + 100
    end = chunks[5].chunk_start_offset + 100
    damaged = data[:start] + bytes(end - start) + data[end:]
    if footer == 'zeroed':            # no summary either: found by scanning, resynchronized
        damaged = damaged[:-40] + bytes(40)
    path = tmp_path / 'hole.mcap'
    path.write_bytes(damaged)
    reader, got = recovered(path)
    assert rows(got) == expected_rows(written, per_chunk, {2, 3, 4, 5})
    if footer == 'intact':            # the summary's chunk index knows each one
        assert [s.offset for s in reader.skipped] == [c.chunk_start_offset for c in chunks[2:6]]
        for s, c in zip(reader.skipped, chunks[2:6]):
            assert s.log_time == (c.message_start_time, c.message_end_time)
        return
    # Chunk 2's head survived; chunks 3 to 5 are a region bounded by the intact chunks 1, 6.
    chunk, region = reader.skipped
    assert chunk.offset == chunks[2].chunk_start_offset and chunk.is_chunk
    assert chunk.log_time == (chunks[2].message_start_time, chunks[2].message_end_time)
    assert region.offset == chunks[2].chunk_start_offset + chunks[2].chunk_length
    assert not region.is_chunk and 'zero-filled' in region.problem
    assert region.log_time == (chunks[1].message_end_time, chunks[6].message_start_time)
    assert region.publish_time == (per_chunk[1][-1].publish_time, per_chunk[6][0].publish_time)
    assert region.describe() in reader.warning


def test_truncation_at_many_offsets(tmp_path, damaged_source):
    data, written, chunks, per_chunk = damaged_source
    header_end = chunks[0].chunk_start_offset
    rng = random.Random(11)
    cuts = sorted({rng.randrange(30, len(data)) for _ in range(50)}
                  | {c.chunk_start_offset for c in chunks}
                  | {c.chunk_start_offset + c.chunk_length for c in chunks}
                  | {c.chunk_start_offset + 30 for c in chunks} | {len(data) - 1})
    path = tmp_path / 'cut.mcap'
    for cut in cuts:
        path.write_bytes(data[:cut])
        with pytest.raises(SessionError) as error:
            SessionReader(path)
        assert 'not finalized' in assert_one_line(error, path)
        reader, got = recovered(path)
        whole = {k for k, c in enumerate(chunks)
                 if c.chunk_start_offset + c.chunk_length <= cut}
        assert rows(got) == expected_rows(written, per_chunk,
                                          set(range(len(chunks))) - whole), cut
        if cut > header_end:
            assert reader.parameters == PARAMETERS.as_dict()
        assert len(reader.skipped) <= 1


def test_damaged_summary_is_bypassed_by_scanning(tmp_path, damaged_source):
    data, written, chunks, per_chunk = damaged_source
    path = tmp_path / 'summary.mcap'
    path.write_bytes(flip(data, len(data) - 60))
    with pytest.raises(SessionError, match='summary CRC mismatch'):
        SessionReader(path)
    reader, got = recovered(path)
    assert 'summary unusable' in reader.warning and not reader.skipped
    assert rows(got) == expected_rows(written, per_chunk, set())


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(position=st.floats(0.0, 1.0), mask=st.integers(1, 255), footer=st.booleans())
def test_any_flipped_byte_costs_at_most_one_chunk(tmp_path, damaged_source, position, mask,
                                                  footer):
    """Anywhere in the chunks (heads included), with or without the summary to guide."""
    data, written, chunks, per_chunk = damaged_source
    first = chunks[0].chunk_start_offset
    last = chunks[-1].chunk_start_offset + chunks[-1].chunk_length
    offset = first + int(position * (last - first - 1))
    damaged = flip(data, offset, mask)
    if not footer:
        damaged = damaged[:-40] + bytes(40)
    path = tmp_path / 'any.mcap'
    path.write_bytes(damaged)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', SessionWarning)
        with SessionReader(path, recover=True) as reader:
            got = rows(reader.messages())
    holder = [k for k, c in enumerate(chunks)
              if c.chunk_start_offset <= offset < c.chunk_start_offset + c.chunk_length]
    assert got in (expected_rows(written, per_chunk, set()),
                   expected_rows(written, per_chunk, set(holder))), offset
    assert len(reader.skipped) <= 1


@pytest.mark.parametrize('byte, mask', [(1, 0x5A), (1, 0x80), (2, 0x01), (5, 0x5A)])
def test_a_damaged_message_index_length_costs_no_chunk_in_a_scan(tmp_path, damaged_source,
                                                                 byte, mask):
    """
    A message index between chunks whose length byte is damaged, no summary to guide.

    The damaged lengths land inside a later chunk (+0x5A00, +0x0100 bytes), in the summary
    (+0x8000), or past the end of the file; a scan that trusted them lost every chunk up to
    there, without a word when it landed in the summary.
    """
    data, written, chunks, per_chunk = damaged_source
    index_offset = min(chunks[3].message_index_offsets.values())
    assert index_offset >= chunks[3].chunk_start_offset + chunks[3].chunk_length
    assert data[index_offset] == 0x07                       # MessageIndex opcode
    damaged = flip(data, index_offset + byte, mask)
    path = tmp_path / 'index.mcap'
    path.write_bytes(damaged[:-40] + bytes(40))
    reader, got = recovered(path)
    assert rows(got) == expected_rows(written, per_chunk, set())
    assert reader.chunk_count == len(chunks)
    (region,) = reader.skipped                 # the rest of that chunk's indexes, read past
    assert not region.is_chunk and region.offset == index_offset
    assert 'damaged message_index record' in region.problem


def test_foreign_and_non_mcap_files_give_their_one_line_errors_with_recover(tmp_path):
    noise = tmp_path / 'noise.mcap'
    noise.write_bytes(random.Random(1).randbytes(5000))
    with pytest.raises(SessionError) as error:
        SessionReader(noise, recover=True)
    assert 'not an MCAP file' in assert_one_line(error, noise)
    for profile, cut in (('', 0), ('', 60), ('ros2', 60)):
        path = tmp_path / f'foreign_{profile or "none"}_{cut}.mcap'
        write_foreign(path, profile, messages=50)
        if cut:                        # not finalized: the scan finds the json channel
            path.write_bytes(path.read_bytes()[:-cut])
        for recover in (False, True):
            with pytest.raises(SessionError) as error:
                load_session(path, recover=recover)
            text = assert_one_line(error, path)
            assert 'foreign' in text or (not recover and 'not finalized' in text)
