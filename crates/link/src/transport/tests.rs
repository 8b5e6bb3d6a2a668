use super::*;

#[test]
fn backoff_doubles_and_caps() {
    let b = Backoff::default();
    let ms = |a| b.delay(a).as_millis();
    assert_eq!(
        [ms(1), ms(2), ms(3), ms(4), ms(5), ms(6), ms(100)],
        [200, 400, 800, 1600, 3200, 5000, 5000]
    );
}
