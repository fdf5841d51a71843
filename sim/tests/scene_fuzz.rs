//! Mutated scene files (lines deleted or repeated, numbers replaced by NaN, inf,
//! absurd or wrong-typed values, text cut anywhere) give a one-line error or a scene
//! without a non-finite number and none a real cell could not have (every length,
//! time and force below 10^5 in SI units); never a panic or a hang.

use qlmpvic_control::rng::Rng;
use qlmpvic_sim::panda::scene::PandaScene;

const NUMBERS: [&str; 12] = ["nan", "inf", "-inf", "1e300", "-1e300", "0", "-1", "\"x\"", "1e6", "-1e6", "1e9", "5000"];

fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    match rng.below(4) {
        0 => {
            lines.remove(rng.below(lines.len()));
        }
        1 => {
            let i = rng.below(lines.len());
            lines.insert(i, lines[i].clone());
        }
        2 => {
            // A number somewhere replaced.
            let with: Vec<usize> =
                (0..lines.len()).filter(|&i| lines[i].contains(|c: char| c.is_ascii_digit()) && !lines[i].trim_start().starts_with('#')).collect();
            if let Some(&i) = with.get(rng.below(with.len().max(1))) {
                let l = &lines[i];
                let start = l.find(|c: char| c.is_ascii_digit() || c == '-').unwrap_or(0);
                let end = start + l[start..].find(|c: char| !(c.is_ascii_digit() || "-+.e".contains(c))).unwrap_or(l.len() - start);
                lines[i] = format!("{}{}{}", &l[..start], NUMBERS[rng.below(NUMBERS.len())], &l[end..]);
            }
        }
        _ => {
            let joined = lines.join("\n");
            let mut cut = rng.below(joined.len());
            while !joined.is_char_boundary(cut) {
                cut -= 1;
            }
            return joined[..cut].to_string();
        }
    }
    lines.join("\n")
}

/// Debug text with its quoted strings left out (a name may say "inf").
fn without_strings(debug: &str) -> String {
    let (mut out, mut quoted, mut escaped) = (String::new(), false, false);
    for c in debug.chars() {
        match (quoted, escaped, c) {
            (true, false, '\\') => escaped = true,
            (true, true, _) => escaped = false,
            (_, false, '"') => quoted = !quoted,
            (false, _, c) => out.push(c),
            _ => {}
        }
    }
    out
}

/// The magnitudes of the numbers in a scene's debug text (`teeth: 24` is the one integer).
fn numbers(shown: &str) -> impl Iterator<Item = f64> + '_ {
    shown.split(|c: char| !(c.is_ascii_digit() || "-+.e".contains(c))).filter_map(|w| w.parse::<f64>().ok()).map(f64::abs)
}

#[test]
fn mutated_scenes_give_a_one_line_error_or_a_finite_scene() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes");
    let mut rng = Rng::new(31);
    let (mut refused, mut loaded) = (0, 0);
    for name in PandaScene::NAMES {
        let text = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
        assert!(PandaScene::parse(&text).is_ok(), "{name} as shipped");
        for k in 0..150 {
            let mut t = mutate(&text, &mut rng);
            if k % 3 == 0 {
                t = mutate(&t, &mut rng);
            }
            match PandaScene::parse(&t) {
                Err(e) => {
                    assert!(!e.is_empty() && !e.contains('\n'), "{name} mutation {k}: {e:?}");
                    refused += 1;
                }
                Ok(s) => {
                    let shown = without_strings(&format!("{s:?}"));
                    assert!(!shown.contains("NaN") && !shown.contains("inf"), "{name} mutation {k} loaded a non-finite scene:\n{t}");
                    let largest = numbers(&shown).fold(0.0, f64::max);
                    assert!(largest < 1e5, "{name} mutation {k} loaded an absurd value ({largest}):\n{t}");
                    loaded += 1;
                }
            }
        }
    }
    eprintln!("{refused} mutated scenes refused, {loaded} loaded");
    assert!(refused > 200 && loaded > 50, "{refused} / {loaded}");
}
