//! Publishing one 1.5 MB camera frame through iceoryx2: zero-copy (loan a sample, fill it in
//! place, send) beside a copy baseline (fill a heap frame, then copy it into the loan), plus
//! what the sources cost per frame (decoding an armlab PNG pair).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::hint::black_box;
use std::mem::MaybeUninit;
use std::path::Path;

use camera_ingest::{FilesSource, Source};
use criterion::{Criterion, criterion_group, criterion_main};
use shared_types::services::{self, ServiceNames};
use shared_types::{CameraFrameV1, FrameSource};

/// What a source would write: a fixed pattern in a heap frame.
fn source_image() -> Box<CameraFrameV1> {
    let mut image = CameraFrameV1::new_boxed(0, 0, FrameSource::VirtualCell);
    for (i, b) in image.rgb.iter_mut().enumerate() {
        *b = (i % 251) as u8;
    }
    for (i, d) in image.depth_raw.iter_mut().enumerate() {
        *d = (i % 2047) as u16;
    }
    image
}

/// The fill every source does: every pixel of the frame written from the image.
fn fill(frame: &mut CameraFrameV1, image: &CameraFrameV1) {
    frame.rgb.copy_from_slice(&image.rgb);
    frame.depth_raw.copy_from_slice(&image.depth_raw);
}

fn publish(c: &mut Criterion) {
    let names = ServiceNames::isolated("camera-bench").unwrap();
    let node = proc_shell::node().unwrap();
    let qos = services::CAMERA_FRAME_QOS;
    let service = qos
        .apply(
            node.service_builder(names.camera_frame())
                .publish_subscribe::<CameraFrameV1>(),
        )
        .open_or_create()
        .unwrap();
    let publisher = qos
        .apply_publisher(service.publisher_builder())
        .create()
        .unwrap();
    let subscriber = qos
        .apply_subscriber(service.subscriber_builder())
        .create()
        .unwrap();
    let image = source_image();
    let mut seq = 0u64;

    let mut group = c.benchmark_group("camera/frame publish (1.5 MB)");
    group.bench_function(
        "zero-copy: loan + init + fill in place + send + receive",
        |b| {
            b.iter(|| {
                seq += 1;
                let uninit = publisher.loan_uninit().unwrap();
                let mut sample =
                    CameraFrameV1::init_sample(uninit, seq, seq, FrameSource::VirtualCell);
                fill(&mut sample, &image);
                sample.send().unwrap();
                let received = subscriber.receive().unwrap().unwrap();
                black_box(received.depth_raw[1000]);
            });
        },
    );
    group.bench_function(
        "copy baseline: fill heap frame, copy into loan + send + receive",
        |b| {
            let mut staging = CameraFrameV1::new_boxed(0, 0, FrameSource::VirtualCell);
            b.iter(|| {
                seq += 1;
                fill(&mut staging, &image);
                staging.seq = seq;
                let mut uninit = publisher.loan_uninit().unwrap();
                let slot: &mut MaybeUninit<CameraFrameV1> = uninit.payload_mut();
                // SAFETY: `staging` is a whole, initialised frame and `slot` has room for one; the
                // two never overlap (heap versus shared memory).
                let sample = unsafe {
                    core::ptr::copy_nonoverlapping(
                        &*staging as *const CameraFrameV1,
                        slot.as_mut_ptr(),
                        1,
                    );
                    uninit.assume_init()
                };
                sample.send().unwrap();
                let received = subscriber.receive().unwrap().unwrap();
                black_box(received.depth_raw[1000]);
            });
        },
    );
    group.bench_function("init_sample alone (loan + init, not sent)", |b| {
        b.iter(|| {
            let uninit = publisher.loan_uninit().unwrap();
            let sample = CameraFrameV1::init_sample(uninit, 0, 0, FrameSource::VirtualCell);
            black_box(sample.seq);
        });
    });
    group.finish();
}

fn sources(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/kinect-armlab-2017");
    let mut files = FilesSource::open(&dir, None, true).unwrap();
    let mut frame = CameraFrameV1::new_boxed(0, 0, FrameSource::Recording);
    c.bench_function(
        "files source: decode one armlab pair (RGB + armlab16 depth) into a frame",
        |b| {
            b.iter(|| black_box(files.fill(&mut frame).unwrap()));
        },
    );
}

criterion_group!(benches, publish, sources);
criterion_main!(benches);
