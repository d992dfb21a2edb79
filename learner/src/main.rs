fn main() {
    eprintln!("error: the learner has no modes yet (see the learner-core issue)");
    std::process::exit(2);
}
