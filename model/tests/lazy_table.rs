//! The vertex cache's table is allocated without writing it: its pages stay unmapped until the
//! build writes them (and can then come as transparent huge pages). Alone in its test binary, so
//! no other test moves the process's resident size meanwhile.

use uplift_model::model::memory::zeroed_rows;

/// Resident bytes of this process (Linux), if known.
fn resident() -> Option<usize> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: usize = statm.split(' ').nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

#[test]
fn a_large_zeroed_table_is_not_written_when_allocated() {
    let Some(before) = resident() else {
        println!("skipped: no /proc/self/statm on this system");
        return;
    };
    let rows = 4_000_000; // 648 MB of 81-sample rows
    let mut table = zeroed_rows::<81>(rows);
    let after = resident().expect("statm");
    assert!(
        after.saturating_sub(before) < 64 << 20,
        "allocating {} MB made {} MB resident",
        (rows * 162) >> 20,
        after.saturating_sub(before) >> 20
    );
    // Reading and writing it works as for any zeroed table.
    assert!(table[rows - 1].iter().all(|&v| v == 0));
    table[rows / 2][80] = 7;
    assert_eq!(table.iter().map(|r| r[80] as usize).sum::<usize>(), 7);
}
