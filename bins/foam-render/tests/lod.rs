//! Level of detail against the explicit foam (docs/model.md §12): a foam of 204 800
//! bubbles on a floor, seen from so far away that a bubble is under a pixel, rendered by
//! the physical model once with every bubble explicit and once with all of them in the
//! far field's medium. The two images must agree in mean radiance within 5 %, and tile by
//! tile within 5 % beyond which they differ no more than two explicit renders differ
//! from each other (the second a quarter pixel aside: noise, the films' glints of the
//! sun, sub-pixel structure).

mod common;

#[test]
fn a_far_foam_as_medium_matches_its_explicit_render() {
    let frame = common::block(80, 32, 80);
    assert!(frame.len() >= 200_000);
    let a = common::compare(&frame, 1.0, 1.0, 64);
    println!("{a:?}");
    assert_eq!(
        (a.kept, a.far),
        (0, frame.len()),
        "every bubble is under a pixel"
    );
    assert!(
        a.foam_pixels > 1500,
        "the foam covers {} pixels",
        a.foam_pixels
    );
    assert!(
        (a.lod / a.explicit - 1.0).abs() < 0.05,
        "mean radiance {} against {}",
        a.lod,
        a.explicit
    );
    assert!(a.tiles >= 20);
    assert!(
        a.excess <= 2.0 * a.noise,
        "tiles differ beyond 5 % by {:.4} (RMS), the explicit renders' noise is {:.4}",
        a.excess,
        a.noise
    );
}
