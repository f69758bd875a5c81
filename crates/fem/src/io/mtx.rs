//! Matrix Market coordinate files (real, symmetric or general), as written by Abaqus,
//! NASTRAN (via DMAP) or scipy. Symmetric files store one triangle; in memory the full
//! matrix is kept.

use crate::{FemError, Result};
use faer::sparse::{SparseColMat, Triplet};
use std::path::Path;

/// Reads a real Matrix Market coordinate matrix.
pub fn read(path: &Path) -> Result<SparseColMat<usize, f64>> {
    let text = std::fs::read_to_string(path).map_err(|e| FemError::io(path, e))?;
    parse(&text, path)
}

/// Parses Matrix Market text; `path` labels errors.
pub fn parse(text: &str, path: &Path) -> Result<SparseColMat<usize, f64>> {
    let err = |line: usize, message: String| FemError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut lines = text.lines().enumerate();
    let (_, header) = lines
        .next()
        .ok_or_else(|| err(1, "empty file; expected a %%MatrixMarket header".into()))?;
    let h: Vec<String> = header
        .split_whitespace()
        .map(|s| s.to_ascii_lowercase())
        .collect();
    if h.len() < 5 || h[0] != "%%matrixmarket" || h[1] != "matrix" || h[2] != "coordinate" {
        return Err(err(
            1,
            "expected \"%%MatrixMarket matrix coordinate real symmetric|general\"".into(),
        ));
    }
    if h[3] != "real" && h[3] != "integer" {
        return Err(err(
            1,
            format!("field \"{}\" is not supported; expected real", h[3]),
        ));
    }
    let symmetric = match h[4].as_str() {
        "symmetric" => true,
        "general" => false,
        s => {
            return Err(err(
                1,
                format!("symmetry \"{s}\" is not supported; expected symmetric or general"),
            ))
        }
    };
    let mut size = None;
    let mut trip = Vec::new();
    let mut expected = 0usize;
    for (i, line) in lines {
        let ln = i + 1;
        let t = line.trim();
        if t.is_empty() || t.starts_with('%') {
            continue;
        }
        let f: Vec<&str> = t.split_whitespace().collect();
        match size {
            None => {
                if f.len() != 3 {
                    return Err(err(
                        ln,
                        "expected the size line \"ROWS COLS ENTRIES\"".into(),
                    ));
                }
                let p = |s: &str| {
                    s.parse::<usize>()
                        .map_err(|_| err(ln, format!("invalid count \"{s}\"")))
                };
                let (r, c, nnz) = (p(f[0])?, p(f[1])?, p(f[2])?);
                if r != c || r == 0 {
                    return Err(err(
                        ln,
                        format!("matrix must be square and non-empty, got {r} x {c}"),
                    ));
                }
                size = Some(r);
                expected = nnz;
                // Never trust a count for allocation: an entry takes at least 6 bytes.
                trip.reserve(nnz.min(text.len() / 6) * if symmetric { 2 } else { 1 });
            }
            Some(n) => {
                if f.len() != 3 {
                    return Err(err(ln, "expected an entry \"ROW COL VALUE\"".into()));
                }
                let idx = |s: &str| -> Result<usize> {
                    let v = s
                        .parse::<usize>()
                        .map_err(|_| err(ln, format!("invalid index \"{s}\"")))?;
                    if v == 0 || v > n {
                        return Err(err(ln, format!("index {v} out of range 1..={n}")));
                    }
                    Ok(v - 1)
                };
                let (r, c) = (idx(f[0])?, idx(f[1])?);
                let v: f64 = f[2]
                    .parse()
                    .map_err(|_| err(ln, format!("invalid value \"{}\"", f[2])))?;
                if !v.is_finite() {
                    return Err(err(ln, format!("value must be finite, got {v}")));
                }
                trip.push(Triplet::new(r, c, v));
                if symmetric && r != c {
                    trip.push(Triplet::new(c, r, v));
                }
            }
        }
    }
    let n = size.ok_or_else(|| err(text.lines().count().max(1), "missing the size line".into()))?;
    let entries = if symmetric {
        trip.iter().filter(|t| t.row >= t.col).count()
    } else {
        trip.len()
    };
    if entries != expected {
        return Err(err(
            text.lines().count(),
            format!("the size line announces {expected} entries, the file has {entries}"),
        ));
    }
    SparseColMat::try_new_from_triplets(n, n, &trip)
        .map_err(|e| FemError::Numeric(format!("{}: {e:?}", path.display())))
}

/// Rebuilds two matrices of equal size on the union of their patterns (explicit zeros),
/// so that `K - sigma M` is a sum of value arrays.
pub fn on_common_pattern(
    a: &SparseColMat<usize, f64>,
    b: &SparseColMat<usize, f64>,
) -> Result<(SparseColMat<usize, f64>, SparseColMat<usize, f64>)> {
    let n = a.nrows();
    if b.nrows() != n {
        return Err(FemError::input(
            "matrices",
            format!("K is {n} x {n} but M is {} x {}", b.nrows(), b.ncols()),
        ));
    }
    let mut col_ptr = vec![0usize];
    let mut rows = Vec::new();
    let mut av = Vec::new();
    let mut bv = Vec::new();
    let (ar, br) = (a.as_ref(), b.as_ref());
    for j in 0..n {
        let mut x: Vec<(usize, f64, f64)> = ar
            .row_idx_of_col(j)
            .zip(ar.val_of_col(j))
            .map(|(i, v)| (i, *v, 0.0))
            .collect();
        x.extend(
            br.row_idx_of_col(j)
                .zip(br.val_of_col(j))
                .map(|(i, v)| (i, 0.0, *v)),
        );
        x.sort_by_key(|e| e.0);
        for e in x {
            if rows.len() > col_ptr[j] && *rows.last().unwrap() == e.0 {
                *av.last_mut().unwrap() += e.1;
                *bv.last_mut().unwrap() += e.2;
            } else {
                rows.push(e.0);
                av.push(e.1);
                bv.push(e.2);
            }
        }
        col_ptr.push(rows.len());
    }
    let sym = faer::sparse::SymbolicSparseColMat::new_checked(n, n, col_ptr, None, rows);
    Ok((
        SparseColMat::new(sym.clone(), av),
        SparseColMat::new(sym, bv),
    ))
}

/// Writes a symmetric matrix (lower triangle, 1-based, 17 significant digits) atomically,
/// streaming through a buffered temporary file (no copy of the text in memory).
pub fn write_symmetric(path: &Path, a: &SparseColMat<usize, f64>, comment: &str) -> Result<()> {
    let ar = a.as_ref();
    let n = a.nrows();
    let mut lower = 0;
    for j in 0..n {
        lower += ar.row_idx_of_col(j).filter(|&i| i >= j).count();
    }
    super::write_atomic_with(path, |w| {
        writeln!(w, "%%MatrixMarket matrix coordinate real symmetric")?;
        for line in comment.lines() {
            writeln!(w, "% {line}")?;
        }
        writeln!(w, "{n} {n} {lower}")?;
        for j in 0..n {
            for (i, v) in ar.row_idx_of_col(j).zip(ar.val_of_col(j)) {
                if i >= j {
                    writeln!(w, "{} {} {:.17e}", i + 1, j + 1, v)?;
                }
            }
        }
        Ok(())
    })
}
