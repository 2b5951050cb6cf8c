//! A farm job's frames split into tasks: `relit render --chunk-of 1001-1200 --chunk 10 --task K`
//! renders the K-th run of 10 frames of the list (K from 0, as Slurm's `SLURM_ARRAY_TASK_ID`
//! counts), so any farm manager's job template can hand each task its number and nothing else.
//!
//! Frames are taken in the order the list names them (`parse_frames`), ten at a time: the last
//! task gets what is left. [`format_frames`] writes a list back in the same syntax, shortest
//! first (runs with one step become `A-BxS`), for resubmitting only the frames a job lacks.
use super::frames::parse_frames;

/// How many tasks of `chunk` frames cover `frames` frames (the last may be shorter).
pub fn task_count(frames: usize, chunk: usize) -> usize {
    frames.div_ceil(chunk.max(1))
}

/// The frames of task `task` (from 0) when `spec` is split into chunks of `chunk` frames.
/// Errors name the argument at fault (`--chunk-of`, `--chunk`, `--task`).
pub fn chunk_of(spec: &str, chunk: usize, task: usize) -> Result<Vec<i64>, String> {
    let frames = parse_frames(spec).map_err(|e| format!("--chunk-of {spec}: {e}"))?;
    split(&frames, chunk)?.into_iter().nth(task).ok_or_else(|| {
        let n = task_count(frames.len(), chunk);
        format!("--task {task}: {spec} in chunks of {chunk} is {n} tasks, numbered 0 to {}", n - 1)
    })
}

/// `frames` in runs of `chunk`, in order.
pub fn split(frames: &[i64], chunk: usize) -> Result<Vec<Vec<i64>>, String> {
    if chunk == 0 {
        return Err("--chunk 0: a chunk needs at least 1 frame".into());
    }
    Ok(frames.chunks(chunk).map(<[i64]>::to_vec).collect())
}

/// A frame list in the farm syntax that [`parse_frames`] reads back as `frames`, in the same
/// order: runs of three or more frames with one step become `A-B` or `A-BxS`, others stand
/// alone (`1,5,10-20,30-40x2`).
pub fn format_frames(frames: &[i64]) -> String {
    let mut items = Vec::new();
    let mut i = 0;
    while i < frames.len() {
        let start = frames[i];
        let mut end = i;
        if let Some(&next) = frames.get(i + 1) {
            let step = next - start;
            if step >= 1 {
                end = i + 1;
                while frames.get(end + 1).is_some_and(|&f| f - frames[end] == step) {
                    end += 1;
                }
                // Two frames are clearer written as two items.
                if end - i < 2 {
                    end = i;
                } else {
                    items.push(if step == 1 { format!("{start}-{}", frames[end]) } else { format!("{start}-{}x{step}", frames[end]) });
                    i = end + 1;
                    continue;
                }
            }
        }
        items.push(start.to_string());
        i = end + 1;
    }
    items.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tasks_take_runs_of_the_list_in_order() {
        assert_eq!(chunk_of("1001-1200", 10, 0), Ok((1001..=1010).collect()));
        assert_eq!(chunk_of("1001-1200", 10, 19), Ok((1191..=1200).collect()));
        assert_eq!(task_count(200, 10), 20);
        // Steps: 1001, 1003, ... 1199 is 100 frames; task 1 is the second ten of them.
        assert_eq!(chunk_of("1001-1200x2", 10, 1), Ok((1021..=1039).step_by(2).collect()));
        // The last task takes what is left.
        assert_eq!(chunk_of("1-25", 10, 2), Ok((21..=25).collect()));
        assert_eq!(task_count(25, 10), 3);
        // Lists in the order written, across items.
        assert_eq!(chunk_of("1,5,10-20", 4, 0), Ok(vec![1, 5, 10, 11]));
        assert_eq!(chunk_of("1,5,10-20", 4, 2), Ok(vec![16, 17, 18, 19]));
        assert_eq!(chunk_of("1,5,10-20", 4, 3), Ok(vec![20]));
        assert_eq!(chunk_of("30-40,1-3", 5, 2), Ok(vec![40, 1, 2, 3]));
        assert_eq!(chunk_of("-4-4x2", 2, 1), Ok(vec![0, 2]));
        assert_eq!(chunk_of("7", 10, 0), Ok(vec![7]));
    }

    #[test]
    fn every_frame_lands_in_exactly_one_task() {
        let spec = "1001-1100x3,5,7-9";
        let all = parse_frames(spec).unwrap();
        let n = task_count(all.len(), 7);
        let joined: Vec<i64> = (0..n).flat_map(|k| chunk_of(spec, 7, k).unwrap()).collect();
        assert_eq!(joined, all);
    }

    #[test]
    fn bad_input_names_the_argument() {
        let err = |s: &str, c: usize, t: usize| chunk_of(s, c, t).unwrap_err();
        assert_eq!(err("1-40", 10, 4), "--task 4: 1-40 in chunks of 10 is 4 tasks, numbered 0 to 3");
        assert_eq!(err("1-40", 0, 0), "--chunk 0: a chunk needs at least 1 frame");
        assert_eq!(err("1-x5", 10, 0), "--chunk-of 1-x5: \"x5\" is not a frame number");
        assert_eq!(err("10-1", 10, 0).split(':').next(), Some("--chunk-of 10-1"));
        assert!(err("", 10, 0).starts_with("--chunk-of : no frames"), "{}", err("", 10, 0));
        assert!(err("1-3,2", 1, 0).contains("named twice"));
    }

    #[test]
    fn formatted_lists_read_back_as_the_same_frames() {
        assert_eq!(format_frames(&[1, 2, 3, 4]), "1-4");
        assert_eq!(format_frames(&[1, 3, 5, 7]), "1-7x2");
        assert_eq!(format_frames(&[1, 2]), "1,2");
        assert_eq!(format_frames(&[5]), "5");
        assert_eq!(format_frames(&[]), "");
        assert_eq!(format_frames(&[1, 5, 10, 11, 12, 30, 32, 34]), "1,5,10-12,30-34x2");
        assert_eq!(format_frames(&[10, 11, 12, 1]), "10-12,1");
        assert_eq!(format_frames(&[-3, -2, -1]), "-3--1");
        for frames in [vec![1, 5, 10, 11, 12, 30, 32, 34], vec![9, 8, 7], vec![-6, -4, -2, 0, 1], vec![1001, 1003, 1004, 1005, 1007]] {
            assert_eq!(parse_frames(&format_frames(&frames)), Ok(frames.clone()), "{}", format_frames(&frames));
        }
    }
}
