//! Usage errors of the command line as one line. clap prints a wrong argument as a block (the
//! error, an indented list of missing arguments, a tip, the usage line and "For more
//! information"); the project's rule is one line on stderr naming what is wrong, so the block is
//! folded here into `ERROR[; tip: ...]; see `surfmap COMMAND --help``.

/// The one-line form of a rendered clap error (`clap::Error::render().to_string()`); `command`
/// (e.g. `surfmap simulate frame`) is the command whose help is named when the error has no
/// usage line of its own.
pub fn one_line(rendered: &str, command: &str) -> String {
    let mut message = Vec::new();
    let mut tips = Vec::new();
    let command_fallback = command;
    let mut command = None;
    for (i, block) in rendered.split("\n\n").enumerate() {
        let lines: Vec<&str> = block
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect();
        let Some(first) = lines.first() else { continue };
        if let Some(usage) = first.strip_prefix("Usage: ") {
            // "Usage: surfmap simulate frame [OPTIONS] --scene <SCENE>": the command's words.
            let words: Vec<&str> = usage
                .split_whitespace()
                .take_while(|w| !w.starts_with(['[', '-', '<']))
                .collect();
            if !words.is_empty() {
                command = Some(words.join(" "));
            }
        } else if first.starts_with("For more information") {
        } else if first.starts_with("tip:") {
            tips.push(lines.join(" "));
        } else if i == 0 || message.is_empty() {
            message.push(lines.join(" "));
        }
    }
    let mut text = message.join(" ");
    if let Some(rest) = text.strip_prefix("error: ") {
        text = rest.to_string();
    }
    for t in tips {
        text.push_str("; ");
        text.push_str(&t);
    }
    text.push_str(&format!(
        "; see `{} --help`",
        command.as_deref().unwrap_or(command_fallback)
    ));
    text
}

/// The command a command line runs, as far as its words are (sub)commands of `root`:
/// `surfmap simulate frame` for `surfmap simulate frame --scene x`.
pub fn command_path(root: &clap::Command, args: &[String]) -> String {
    let mut path = vec![root.get_name().to_string()];
    let mut cmd = root;
    for a in args.iter().skip(1) {
        match cmd.find_subcommand(a) {
            Some(sub) => {
                path.push(sub.get_name().to_string());
                cmd = sub;
            }
            None => break,
        }
    }
    path.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_arguments_are_listed_on_the_line() {
        let r = "error: the following required arguments were not provided:\n  --out <OUT>\n  \
                 --frame <FRAME>\n\nUsage: surfmap calibrate --frame <FRAME> --out <OUT>\n\nFor \
                 more information, try '--help'.\n";
        assert_eq!(
            one_line(r, "surfmap"),
            "the following required arguments were not provided: --out <OUT> --frame <FRAME>; \
             see `surfmap calibrate --help`"
        );
    }

    #[test]
    fn tips_are_kept_and_the_subcommand_is_named() {
        let r = "error: unexpected argument '--sceen' found\n\n  tip: a similar argument exists: \
                 '--scene'\n\nUsage: surfmap simulate frame [OPTIONS] --scene <SCENE> --out \
                 <OUT>\n\nFor more information, try '--help'.\n";
        assert_eq!(
            one_line(r, "surfmap"),
            "unexpected argument '--sceen' found; tip: a similar argument exists: '--scene'; see \
             `surfmap simulate frame --help`"
        );
    }

    #[test]
    fn an_error_without_usage_names_the_given_command() {
        let r = "error: invalid value 'x' for '--views <VIEWS>': invalid digit found in \
                 string\n\nFor more information, try '--help'.\n";
        let line = one_line(r, "surfmap plan");
        assert!(!line.contains('\n'));
        assert!(
            line.starts_with("invalid value 'x' for '--views <VIEWS>'"),
            "{line}"
        );
        assert!(line.ends_with("see `surfmap plan --help`"), "{line}");
    }
}
