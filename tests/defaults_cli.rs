//! `pmsgp defaults` prints a scene file that loads back to exactly the documented defaults.

mod common;

#[test]
fn printed_defaults_load_back_as_the_default_scene() {
    let o = common::pmsgp(&["defaults"], &[]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let scene = pmsgp::scene::Scene::from_toml(std::path::Path::new("defaults.toml"), &text).unwrap();
    let expected = pmsgp::scene::SceneSpec {
        name: Some("defaults".into()),
        ..Default::default()
    };
    assert_eq!(scene.spec, expected);
}
