//! Rendered ChArUco views (or any board: BOARD, e.g. `aprilgrid:6x6:88mm:0.3`) through a 200°
//! rig, half of them cut by the image circle, with their exact corners: the data of
//! `benches/charuco_vs_opencv.py` and `benches/aprilgrid_vs_opencv.py` (this detector against
//! OpenCV's `CharucoDetector` / `ArucoDetector` on the same images) and of the README's overlays.
//!
//! cargo run --release --example charuco_views -- DIR [VIEWS] [CUT] [SEED] [NEAR_MM] [FAR_MM] [MODEL] [BOARD]
//!
//! Writes DIR/left/left_K.png, DIR/right/right_K.png and DIR/truth.json: the board, the rig
//! (calibration@1) and, per image, every inner corner that lies in the frame and inside the
//! lens' field as `[id, x, y]` (pixel centres at integer coordinates, as everywhere here).

use fisheye_stereo::detect::Board;
use fisheye_stereo::testbench::board_views::RimScene;
use serde_json::json;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(
        args.next().ok_or("usage: charuco_views DIR [VIEWS] [CUT] [SEED] [NEAR_MM] [FAR_MM] [MODEL] [BOARD]")?,
    );
    let views: usize = args.next().map(|a| a.parse()).transpose()?.unwrap_or(12);
    let cut: usize = args.next().map(|a| a.parse()).transpose()?.unwrap_or(views / 2);
    let seed: u64 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(7);
    let near: f64 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(400.0);
    let far: f64 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(800.0);
    let name = args.next().unwrap_or_else(|| "equidistant".into());
    let model = fisheye_stereo::ProjectionModel::from_name(&name).ok_or(format!("unknown model `{name}`"))?;
    let board: Board = args.next().unwrap_or_else(|| "charuco:11x8:30:22:DICT_5X5_100".into()).parse()?;
    let scene = RimScene::with_model(&board, views, cut, seed, (near, far), model);
    for side in ["left", "right"] {
        std::fs::create_dir_all(dir.join(side))?;
    }
    let mut images = Vec::new();
    for k in 0..views {
        let pair = scene.render(k, &board);
        for (cam, side) in ["left", "right"].into_iter().enumerate() {
            let name = format!("{side}/{side}_{k}.png");
            pair[cam].save(dir.join(&name))?;
            let corners: Vec<[f64; 3]> = scene
                .visible_corners(k, cam, &board)
                .iter()
                .enumerate()
                .filter_map(|(id, p)| p.map(|p| [id as f64, p.x, p.y]))
                .collect();
            images.push(json!({ "image": name, "cut": corners.len() < board.len(), "visible": corners }));
        }
    }
    let truth = json!({
        "board": board.to_string(),
        "squares": [board.squares().0, board.squares().1],
        "square_mm": board.square,
        "marker_mm": board.markers().map(|m| m.size),
        "aprilgrid": board.aprilgrid().map(|g| json!({
            "tag_cols": g.tag_cols, "tag_rows": g.tag_rows, "tag_mm": g.tag_size, "spacing": g.spacing
        })),
        "field_deg": scene.field_deg,
        "distance_mm": [near, far],
        "model": model.name(),
        "rig": scene.rig.to_json(),
        "images": images,
    });
    std::fs::write(dir.join("truth.json"), serde_json::to_string_pretty(&truth)?)?;
    println!("wrote {views} rendered pairs ({cut} cut by the image circle) and truth.json into {}", dir.display());
    Ok(())
}
