//! The paper's reference values, compiled into the crate so that a report needs nothing outside
//! the repository (`data/paper-table1.csv`, read with `csv` + serde).

use crate::table::PaperRow;
use granpack_protocol::Protocol;
use serde::Deserialize;

/// Table 1 of Agnolin & Roux (2005) as CSV (see `data/README.md`).
pub const PAPER_TABLE1_CSV: &str = include_str!("../data/paper-table1.csv");

/// One line of `paper-table1.csv` (extra columns such as `note` are ignored).
#[derive(Debug, Deserialize)]
struct PaperLine {
    state: Protocol,
    phi: f64,
    phi_rms: f64,
    z_star: f64,
    z_star_rms: f64,
    f0_percent: f64,
    f0_rms_percent: f64,
}

/// Parse a Table 1 CSV with the columns `state,phi,phi_rms,z_star,z_star_rms,f0_percent,
/// f0_rms_percent` (any order, more columns allowed).
pub fn parse_paper_table(text: &str) -> Result<Vec<(Protocol, PaperRow)>, String> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut out = Vec::new();
    for line in reader.deserialize::<PaperLine>() {
        let l = line.map_err(|e| e.to_string())?;
        out.push((
            l.state,
            PaperRow {
                phi: (l.phi, l.phi_rms),
                z_star: (l.z_star, l.z_star_rms),
                f0_percent: (l.f0_percent, l.f0_rms_percent),
            },
        ));
    }
    if out.is_empty() {
        return Err("no lines".into());
    }
    Ok(out)
}

/// The paper's Table 1 (the compiled-in [`PAPER_TABLE1_CSV`]).
pub fn paper_table() -> Vec<(Protocol, PaperRow)> {
    parse_paper_table(PAPER_TABLE1_CSV).expect("the compiled-in paper-table1.csv parses (tested)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compiled_in_table_has_the_four_states_of_the_paper() {
        let t = paper_table();
        let states: Vec<Protocol> = t.iter().map(|(p, _)| *p).collect();
        assert_eq!(states, [Protocol::A, Protocol::B, Protocol::C, Protocol::D]);
        // Spot values as printed in the paper's Table 1.
        assert_eq!(t[0].1.z_star, (6.074, 0.002));
        assert_eq!(t[1].1.phi, (0.627, 0.0002));
        assert_eq!(t[2].1.f0_percent, (13.3, 0.5));
        assert_eq!(t[3].1.phi, (0.606, 0.002));
    }

    #[test]
    fn bad_tables_are_errors() {
        assert!(parse_paper_table("state,phi\nA,0.6\n").is_err());
        assert!(parse_paper_table("").is_err());
        assert!(
            parse_paper_table(
                "state,phi,phi_rms,z_star,z_star_rms,f0_percent,f0_rms_percent\nE,1,1,1,1,1,1\n"
            )
            .is_err()
        );
    }
}
