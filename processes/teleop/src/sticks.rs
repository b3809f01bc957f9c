//! [`Sticks`]: keys to a velocity command, with the dead-man rule: each axis holds the speed
//! its key set while the key keeps coming (a held key repeats), and drops to zero 0.5 s
//! after its last press, so a released key, a lost terminal or a crashed reader stops the
//! drone.

use crate::keys::Key;

/// What a key does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Moves along an axis (0 right, 1 forward, 2 up) in a direction (±1).
    Axis(usize, f32),
    /// Every axis to zero at once.
    Stop,
    /// Ends teleop (the run ends, and its ordered stop lands the drone).
    Quit,
}

/// The key map: `a`/`d` (or ←/→) left/right, `w`/`s` (or ↑/↓) forward/back, `r`/`f` up/down,
/// space stop, `q` or Ctrl-C quit.
pub fn action(key: Key) -> Option<Action> {
    Some(match key {
        Key::Char('d') | Key::Right => Action::Axis(0, 1.0),
        Key::Char('a') | Key::Left => Action::Axis(0, -1.0),
        Key::Char('w') | Key::Up => Action::Axis(1, 1.0),
        Key::Char('s') | Key::Down => Action::Axis(1, -1.0),
        Key::Char('r') => Action::Axis(2, 1.0),
        Key::Char('f') => Action::Axis(2, -1.0),
        Key::Char(' ') => Action::Stop,
        Key::Char('q') | Key::Interrupt => Action::Quit,
        Key::Char(_) => return None,
    })
}

/// The three axes and when each was last pressed.
#[derive(Debug, Clone)]
pub struct Sticks {
    speed: f32,
    dead_man_ns: u64,
    /// Per axis: the value and when its key last came (ns).
    axes: [Option<(f32, u64)>; 3],
}

impl Sticks {
    /// Sticks moving at `speed` (normalised) per key, each zeroed `dead_man_s` after its
    /// last key.
    pub fn new(speed: f32, dead_man_s: f64) -> Self {
        Self {
            speed,
            dead_man_ns: (dead_man_s * 1e9) as u64,
            axes: [None; 3],
        }
    }

    /// Takes `action` at `now_ns` (quitting is the caller's).
    pub fn press(&mut self, action: Action, now_ns: u64) {
        match action {
            Action::Axis(axis, sign) => {
                if let Some(a) = self.axes.get_mut(axis) {
                    *a = Some((sign * self.speed, now_ns));
                }
            }
            Action::Stop => self.axes = [None; 3],
            Action::Quit => {}
        }
    }

    /// The command at `now_ns`: each axis's value while its key is fresh, else zero.
    pub fn command(&self, now_ns: u64) -> [f32; 3] {
        self.axes.map(|a| match a {
            Some((v, at)) if now_ns.saturating_sub(at) <= self.dead_man_ns => v,
            _ => 0.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_held_key_holds_its_axis_and_half_a_second_of_silence_zeroes_it() {
        let mut s = Sticks::new(0.4, 0.5);
        assert_eq!(s.command(0), [0.0; 3]);
        s.press(Action::Axis(1, 1.0), 0);
        s.press(Action::Axis(0, -1.0), 100 * MS);
        assert_eq!(s.command(200 * MS), [-0.4, 0.4, 0.0]);
        // Forward repeats; left was released.
        s.press(Action::Axis(1, 1.0), 400 * MS);
        assert_eq!(s.command(550 * MS), [-0.4, 0.4, 0.0]);
        assert_eq!(
            s.command(601 * MS),
            [0.0, 0.4, 0.0],
            "left: 0.5 s after its key"
        );
        assert_eq!(s.command(901 * MS), [0.0; 3], "forward too");
        s.press(Action::Axis(2, -1.0), MS);
        s.press(Action::Stop, 2 * MS);
        assert_eq!(s.command(3 * MS), [0.0; 3], "space stops at once");
    }

    #[test]
    fn the_map_covers_every_axis_both_ways() {
        let keys = ['d', 'a', 'w', 's', 'r', 'f'];
        let actions: Vec<_> = keys.iter().filter_map(|&c| action(Key::Char(c))).collect();
        for axis in 0..3 {
            for sign in [1.0, -1.0] {
                assert!(actions.contains(&Action::Axis(axis, sign)));
            }
        }
        assert_eq!(action(Key::Interrupt), Some(Action::Quit));
        assert_eq!(action(Key::Char('x')), None);
    }
}
