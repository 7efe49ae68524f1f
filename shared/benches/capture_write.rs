//! Cost and size of writing a log: the committed 30 s closed-loop capture (every record, as the
//! logger would write them) into an in-memory MCAP at zstd levels 1 and 3 (`capture_write_zstd1`,
//! `capture_write_zstd3`, the shipped one being `COMPRESSION_LEVEL`). The file size of each level
//! is printed once before the measurement.

use std::hint::black_box;
use std::io::Cursor;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use heliwind_shared::capture::{CaptureWriter, Record, read_capture};

fn write(records: &[Record], level: u32) -> usize {
    let mut w = CaptureWriter::with_compression_level(Cursor::new(Vec::new()), "bench", level)
        .expect("writer");
    for r in records {
        r.message
            .write_to(&mut w, &r.topic, r.publish_time)
            .expect("write");
    }
    w.finish().expect("finish").into_inner().len()
}

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/paper-closed-30s.mcap");
    let capture = read_capture(&path).expect("the committed capture");
    let records = &capture.records;
    for level in [1, 3] {
        println!(
            "zstd level {level}: {} records, {} bytes",
            records.len(),
            write(records, level)
        );
    }
    for level in [1, 3] {
        c.bench_function(&format!("capture_write_zstd{level}"), |b| {
            b.iter(|| black_box(write(records, level)))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
