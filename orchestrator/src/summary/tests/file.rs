use super::with_x_star;
use super::*;
use crate::summary::file::{X_STAR_FILE, X_STAR_INLINE_MAX};

#[test]
fn a_large_x_star_goes_beside_the_summary_and_reads_back_to_the_bit() {
    let dir = std::env::temp_dir().join(format!("cpsgd-x-star-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let d = X_STAR_INLINE_MAX + 1;
    let x: Vec<f64> = (0..d)
        .map(|i| (i as f64 * 0.37).sin() * 10f64.powi(i as i32 % 40 - 20))
        .collect();
    write(&dir, &with_x_star(x.clone())).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join(SUMMARY_FILE)).unwrap()).unwrap();
    assert!(
        json.get("x_star").is_none(),
        "x* is not inline above the size"
    );
    assert_eq!(json["x_star_file"], X_STAR_FILE);
    let back = read(&dir).unwrap();
    assert_eq!(back.x_star.len(), d);
    assert!(
        back.x_star
            .iter()
            .zip(&x)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
    // what problem.x_star_file accepts
    let csv = std::fs::read_to_string(dir.join(X_STAR_FILE)).unwrap();
    assert_eq!(shared::problem::parse_x_star_csv(&csv, "x", d).unwrap(), x);
    // a damaged file is an error naming it
    std::fs::write(dir.join(X_STAR_FILE), "1,2\n").unwrap();
    let err = format!("{:#}", read(&dir).unwrap_err());
    assert!(err.contains(X_STAR_FILE), "{err}");
    // small x* stays inline, and no file is written for it
    std::fs::remove_file(dir.join(X_STAR_FILE)).unwrap();
    write(&dir, &with_x_star(vec![0.25, -1.5])).unwrap();
    assert!(!dir.join(X_STAR_FILE).exists());
    assert_eq!(read(&dir).unwrap().x_star, [0.25, -1.5]);
    // a summary does not point outside its folder
    let mut s = with_x_star(vec![1.0]);
    s.x_star_file = Some("../x.csv".into());
    std::fs::write(dir.join(SUMMARY_FILE), serde_json::to_string(&s).unwrap()).unwrap();
    assert!(format!("{:#}", read(&dir).unwrap_err()).contains("not a file name"));
    std::fs::remove_dir_all(&dir).unwrap();
}
