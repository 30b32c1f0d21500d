//! Every fusion method advanced block by block gives exactly its output for the whole
//! series at once, wherever the blocks are cut: inside a window's covered rows, at a
//! segment boundary, inside the warm-up or the calibration span.

mod common;

use common::simulate::{garch11, normal, rng};
use common::{clipped, first_rows};
use gyrofuse::fusion::baseline::{self, BaselineOptions};
use gyrofuse::fusion::fuser::Fuser;
use gyrofuse::fusion::method::Method;
use gyrofuse::fusion::rolling::{
    estimate_windows, fuse_keeping, Correlation, Fusion, Keep, RollingFuser, RollingOptions,
};
use gyrofuse::series::{ModelSeries, Segment};

/// Four gyros with GARCH noise, a gap (two segments), missing samples, a stretch where one
/// gyro is stuck (its windows leave it out), one where two gyros are the same (no
/// correlation model: the windows carry an earlier model on) and one where every gyro is
/// missing (the windows fall back on the average).
fn series() -> ModelSeries {
    let t = 2600;
    let mut r = rng(11);
    let common: Vec<f64> = (0..t).map(|_| 0.02 * normal(&mut r)).collect();
    let mut rates: Vec<Vec<f64>> = (0..4)
        .map(|g| {
            let e = garch11(&mut r, t, 0.0, 1e-4 * (g + 1) as f64, 0.08, 0.85);
            e.iter().zip(&common).map(|(a, b)| a + b).collect()
        })
        .collect();
    for k in [37, 38, 900, 1701] {
        rates[k % 4][k] = f64::NAN;
    }
    for v in &mut rates[2][500..760] {
        *v = 0.25; // stuck
    }
    // gyro4 a copy of gyro2: two perfectly correlated series, no DCC (windows fall back
    // on the last good one's model, for longer than a window: its filter runs again from
    // that window's start)
    let copy = rates[1][650..1150].to_vec();
    rates[3][650..1150].copy_from_slice(&copy);
    for g in &mut rates {
        for v in &mut g[1900..1915] {
            *v = f64::NAN;
        }
    }
    let mut timestamps: Vec<i64> = (0..t as i64).map(|k| 1_700_000_000_000_000_000 + k * 1_000_000_000).collect();
    for ts in &mut timestamps[1200..] {
        *ts += 3_600_000_000_000; // an hour's gap
    }
    ModelSeries {
        gyros: (1..=4).map(|g| format!("gyro{g}")).collect(),
        rate_hz: 1.0,
        timestamps: timestamps.into(),
        rates: rates.into_iter().map(Into::into).collect(),
        segments: vec![Segment { start: 0, end: 1200 }, Segment { start: 1200, end: t }],
        temperatures: None,
    }
}

/// Block ends: pseudo-random lengths from 1 to about 300 rows, then the end.
fn cuts(len: usize, seed: u64) -> Vec<usize> {
    let mut st = seed;
    let mut out = Vec::new();
    let mut at = 0;
    loop {
        st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        at += 1 + (st >> 33) as usize % 300;
        if at >= len {
            out.push(len);
            return out;
        }
        out.push(at);
    }
}

/// The fuser run block by block, the blocks appended.
fn in_blocks(mut fuser: Box<dyn Fuser + '_>, s: &ModelSeries, seed: u64) -> Fusion {
    let mut whole: Option<Fusion> = None;
    for to in cuts(s.len(), seed) {
        let block = fuser.advance(s, to);
        assert_eq!((block.start, block.end()), (fuser.done() - block.mode.len(), to));
        match whole.as_mut() {
            Some(w) => w.append(block),
            None => whole = Some(block),
        }
    }
    let mut whole = whole.expect("at least one block");
    whole.conditional = fuser.finish();
    whole
}

/// Equal to the last bit (NaN included): the debug form prints every float exactly.
fn assert_same(a: &Fusion, b: &Fusion, what: &str) {
    assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}: blocks differ from the whole");
}

#[test]
fn every_method_fused_in_blocks_equals_the_whole() {
    let s = series();
    let opts = RollingOptions { window: 200, step: 25, shard_windows: 8, ..RollingOptions::default() };
    let estimates = estimate_windows(&s, &opts);
    assert!(estimates.len() > 50);
    for correlation in [Correlation::Dynamic, Correlation::Constant] {
        let opts = RollingOptions { correlation, ..opts.clone() };
        for keep in [Keep::All, Keep::Comparison { figures: false }] {
            let whole = fuse_keeping(&s, &opts, &estimates, keep);
            for seed in [1, 2, 3] {
                let blocks = in_blocks(Box::new(RollingFuser::new(&s, &opts, &estimates, keep)), &s, seed);
                assert_same(&blocks, &whole, &format!("{correlation:?} {keep:?} cut {seed}"));
            }
        }
    }
    let options = BaselineOptions { calibration_span: 300, ..BaselineOptions::default() };
    let params = baseline::parameters(&s, &options, gyrofuse::fusion::errors::ErrorModel::Outputs);
    for method in [Method::Average, Method::KalmanRw, Method::KalmanMarkov, Method::StaticOlc] {
        let whole = baseline::run_keeping(method, &s, &params, Keep::All);
        for seed in [1, 2, 3] {
            let mut fuser = baseline::fuser(method, &s, &params, Keep::All);
            let mut blocks: Option<Fusion> = None;
            for to in cuts(s.len(), seed) {
                let b = fuser.advance(&s, to);
                match blocks.as_mut() {
                    Some(w) => w.append(b),
                    None => blocks = Some(b),
                }
            }
            assert_eq!(fuser.notes(), whole.notes.as_slice(), "{method} notes");
            assert_same(&blocks.expect("blocks"), &whole.fusion, &format!("{method} cut {seed}"));
        }
    }
}

#[test]
fn the_blocks_cover_what_the_test_means_to_cut() {
    // the series must exercise what the blocks are cut across
    let s = series();
    let opts = RollingOptions { window: 200, step: 25, shard_windows: 8, ..RollingOptions::default() };
    let f = fuse_keeping(&s, &opts, &estimate_windows(&s, &opts), Keep::All);
    let outcomes: Vec<String> = f.windows.iter().map(|w| format!("{:?}", w.outcome)).collect();
    assert!(outcomes.iter().any(|o| o.starts_with("FallbackPrevious")), "a window falls back on an earlier model");
    assert!(outcomes.iter().any(|o| o == "FallbackAverage"), "a window falls back on the average");
    assert!(f.windows.iter().any(|w| w.gyros[2].excluded.is_some()), "the stuck gyro is left out");
    assert!(cuts(s.len(), 1).iter().any(|&c| f.windows.iter().any(|w| w.end < c && c < w.cover_end)));
}

/// Appends rows `[series.len(), len)` of `s` to `series`, as the resampler does.
fn grow(series: &mut ModelSeries, s: &ModelSeries, len: usize) {
    for t in series.len()..len {
        series.timestamps.push(s.timestamps.at(t));
        for (c, r) in series.rates.iter_mut().zip(&s.rates) {
            c.push(r[t]);
        }
    }
    series.segments = clipped(&s.segments, len);
}

/// What a run does while it reads: shards cut from the final rows of the growing series,
/// their estimates coming back late and out of order, released in time order by the
/// assembler, the fusion advanced as far as they allow, and the series' rates dropped
/// behind what the planner, the assembler and the fuser still need (reading a dropped row
/// panics). The result equals estimating and fusing the whole series.
#[test]
fn fused_while_the_series_grows_equals_the_whole() {
    use gyrofuse::fusion::rolling::{Assembler, ShardPlanner};
    let s = series();
    let opts = RollingOptions { window: 200, step: 25, shard_windows: 3, ..RollingOptions::default() };
    for keep in [Keep::All, Keep::Comparison { figures: false }] {
        let whole = fuse_keeping(&s, &opts, &estimate_windows(&s, &opts), keep);
        for seed in [4, 5] {
            let mut planner = ShardPlanner::new(&opts);
            let mut assembler = Assembler::new(&opts);
            let mut fuser = RollingFuser::new(&s, &opts, &[], keep);
            let mut late = Vec::new();
            let mut fused: Option<Fusion> = None;
            let mut advanced = 0;
            let mut prefix = first_rows(&s, 0);
            let mut trimmed = 0;
            for (i, len) in cuts(s.len(), seed).into_iter().enumerate() {
                grow(&mut prefix, &s, len);
                // the decisions lag the rows read (by less than a step, or more)
                let rows = len.saturating_sub(if seed == 4 { 10 } else { 30 });
                late.extend(planner.ready_within(&prefix, rows).iter().map(|j| j.run(&opts, &|| {})));
                // every other time, the shards finished so far come back, newest first
                if i % 2 == 1 {
                    while let Some(shard) = late.pop() {
                        assembler.add(shard);
                    }
                }
                fuser.feed(&assembler.release(&prefix, rows, false));
                let to = assembler.fusable(&prefix, rows, false);
                assert!(to <= rows && to >= fuser.done());
                if to > fuser.done() {
                    let b = fuser.advance(&prefix, to);
                    advanced += 1;
                    match fused.as_mut() {
                        Some(w) => w.append(b),
                        None => fused = Some(b),
                    }
                }
                let keep = fuser.needed_from().min(planner.needed_from()).min(assembler.needed_from()).min(rows);
                prefix.trim_before(keep);
                trimmed = trimmed.max(prefix.first_row());
            }
            assert!(advanced > 5, "the fusion advanced while the series grew ({advanced} times)");
            assert!(trimmed > s.len() / 2, "the rows behind the readers were dropped (up to row {trimmed})");
            late.extend(planner.ready(&prefix, true).iter().map(|j| j.run(&opts, &|| {})));
            for shard in late {
                assembler.add(shard);
            }
            fuser.feed(&assembler.release(&prefix, s.len(), true));
            assert_eq!(assembler.fusable(&prefix, s.len(), true), s.len());
            let b = fuser.advance(&prefix, s.len());
            let mut fused = match fused {
                Some(mut w) => {
                    w.append(b);
                    w
                }
                None => b,
            };
            fused.conditional = Box::new(fuser).finish();
            assert_same(&fused, &whole, &format!("{keep:?} grown {seed}"));
        }
    }
}
