mod common;

#[test]
fn library_materials_parse_with_the_seed_values() {
    let b = common::basalt();
    assert_eq!(b.eos.reference_density(), Some(2700.0));
    assert_eq!(b.rheology.cold_shear_modulus(), 22.7e9);
    let i = common::ice();
    assert_eq!(i.eos.bulk_modulus(), Some(9.47e9));
}
