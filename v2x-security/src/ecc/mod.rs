//! P-256 arithmetic for ECDSA, in safe Rust: field ([`field`]), points
//! ([`point`]), fixed-base tables and wNAF ([`mul`]), and a variable-time
//! inversion ([`inv`]). p256 remains the reference (the tests compare
//! with it) and does keys, encodings and the scalar field's products.

pub(crate) mod ecdsa;
pub(crate) mod field;
pub(crate) mod inv;
pub(crate) mod mul;
pub(crate) mod nonce;
pub(crate) mod point;

#[cfg(test)]
mod timing {
    use super::*;
    use p256::Scalar;
    use std::hint::black_box;
    use std::time::Instant;

    fn t(name: &str, n: u32, mut f: impl FnMut()) {
        let s = Instant::now();
        for _ in 0..n {
            f();
        }
        println!(
            "{name}: {:.0} ns",
            s.elapsed().as_nanos() as f64 / f64::from(n)
        );
    }

    /// `cargo test -p v2x-security --lib timing -- --ignored --nocapture`
    #[test]
    #[ignore = "timings, not a test"]
    fn print_timings() {
        let a = field::Fe::from_limbs([5, 6, 7, 8]);
        let mut x = a;
        t("fe mul", 200_000, || x = black_box(x).mul(&a));
        t("fe square", 200_000, || x = black_box(x).square());
        t("fe invert (Fermat)", 2_000, || x = black_box(x).invert());
        let k = [
            0x1234_5678_9ABC_DEF1u64,
            77,
            0xFFFF_0000_1111_2222,
            0x7FFF_FFFF_0000_0001,
        ];
        // 64 different values in turn (the branches are then not all
        // predicted).
        let values: Vec<[u64; 4]> = (0..64u64)
            .map(|i| mul::scalar_limbs(&Scalar::from(i + 2).invert().unwrap()))
            .collect();
        let mut i = 0;
        t("invert_vartime mod n (64 values)", 2_000, || {
            i += 1;
            black_box(inv::invert_vartime(black_box(&values[i % 64]), &ecdsa::N));
        });
        t("invert_stein mod n (64 values)", 2_000, || {
            i += 1;
            black_box(inv::invert_stein(black_box(&values[i % 64]), &ecdsa::N));
        });
        use p256::elliptic_curve::ops::Invert;
        let scalars: Vec<Scalar> = (0..64u64)
            .map(|i| Scalar::from(i + 2).invert().unwrap())
            .collect();
        t("p256 Scalar::invert_vartime (64 values)", 2_000, || {
            i += 1;
            black_box(black_box(&scalars[i % 64]).invert_vartime());
        });
        t("p256 Scalar::invert (64 values)", 2_000, || {
            i += 1;
            black_box(black_box(&scalars[i % 64]).invert());
        });
        let g = crate::table::KeyTable::generator().comb();
        let q = point::Affine::from_p256(
            &(p256::ProjectivePoint::GENERATOR * Scalar::from(99u64)).to_affine(),
        )
        .unwrap();
        t("G comb w7 mul_ct", 2_000, || {
            black_box(g.mul_ct(black_box(&k)));
        });
        t("G comb w7 mul_vartime", 2_000, || {
            black_box(g.mul_vartime(black_box(&k)));
        });
        let c6 = mul::Comb::new(&q, 6);
        t("key comb w6 mul_vartime", 2_000, || {
            black_box(c6.mul_vartime(black_box(&k)));
        });
        t("key comb w6 build", 10, || {
            black_box(mul::Comb::new(black_box(&q), 6));
        });
        t("wnaf5 mul", 2_000, || {
            black_box(mul::mul_wnaf_vartime(black_box(&q), black_box(&k)));
        });
        let j = g.mul_vartime(&k);
        t("double", 20_000, || {
            black_box(black_box(j).double());
        });
        t("add_mixed_vartime", 20_000, || {
            black_box(black_box(j).add_mixed_vartime(&q));
        });
        t("add_vartime", 20_000, || {
            black_box(black_box(j).add_vartime(&j.double()));
        });
        let key = p256::ecdsa::SigningKey::from_bytes(&[7u8; 32].into()).unwrap();
        let digest = [9u8; 32];
        t("sign_digest", 2_000, || {
            black_box(crate::cert::sign_digest(&key, black_box(&digest)));
        });
        let order = p256::FieldBytes::from(crate::cert::ORDER);
        t("rfc6979 generate_k", 2_000, || {
            black_box(rfc6979::generate_k::<sha2::Sha256, _>(
                &[7u8; 32].into(),
                &order,
                black_box(&digest.into()),
                &[],
            ));
        });
        t("nonce::generate_k", 2_000, || {
            black_box(nonce::generate_k(
                &[7u8; 32],
                &crate::cert::ORDER,
                black_box(&digest),
            ));
        });
        let sig = crate::cert::sign_digest(&key, &digest);
        t("verify_digest (untabled)", 2_000, || {
            black_box(crate::cert::verify_digest(
                key.verifying_key(),
                black_box(&digest),
                &sig,
            ));
        });
        let table = crate::table::KeyTable::new(&(*key.verifying_key().as_affine()).into());
        t("verify_digest_table", 2_000, || {
            black_box(crate::cert::verify_digest_table(
                &table,
                black_box(&digest),
                &sig,
            ));
        });
        let sec1 = key.verifying_key().to_encoded_point(true);
        t("VerifyingKey decompress (from_sec1)", 2_000, || {
            black_box(
                p256::ecdsa::VerifyingKey::from_sec1_bytes(black_box(sec1.as_bytes())).unwrap(),
            );
        });
    }
}
