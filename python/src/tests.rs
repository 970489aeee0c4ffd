//! Tests of the bindings' Rust side.

use super::*;
use uplift_model::Model;

/// Uplifting each distinct texel once gives every row bit for bit what uplifting each texel
/// does.
#[test]
fn deduplicated_rows_are_the_per_texel_rows() {
    let (all, _) = uplift_formats::builtin("tcs").expect("built-in tcs");
    let constraints: Vec<_> = all.into_iter().take(4).collect();
    let config = FitConfig {
        base_depth: 3,
        ..Default::default()
    };
    let model = Model::fit(&config, &constraints, &|_, _, _| {}).expect("fit");
    // 7919 texels over 251 colours, repeating out of order.
    let texels: Vec<[u8; 3]> = (0..7919u32)
        .map(|i| {
            let c = (i * 97) % 251;
            [
                (c * 7 % 256) as u8,
                (c * 13 % 256) as u8,
                (c * 29 % 256) as u8,
            ]
        })
        .collect();
    let mut fast = vec![0f32; texels.len() * N_SAMPLES];
    assert!(deduplicated(&model, &texels, &mut fast));
    for (q, row) in texels.iter().zip(fast.chunks_exact(N_SAMPLES)) {
        let mut one = [0f32; N_SAMPLES];
        model
            .query(RgbInput::Srgb8(*q))
            .expect("query")
            .eval_grid(&mut one);
        let same = row
            .iter()
            .zip(&one)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "texel {q:?}");
    }
}
