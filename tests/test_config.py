

def test_key_of_names_the_config_key_of_a_model_level_field():
    from strongarm.config import load_example

    g = load_example("gadi2013")
    assert g.key_of("d1") == "human.d1" and g.key_of("d2") == "human.d2"
    assert g.key_of("human.d1") == "human.d1" and g.key_of("--rate") == "--rate"
    assert g.key_of("delays") == "delays" and g.key_of(None) is None
    assert g.key_of("type") == "type"  # a table's kind is not a number: never a slider's key
    assert load_example("kazerooni_part2").key_of("d1") == "d1"  # no such key there
